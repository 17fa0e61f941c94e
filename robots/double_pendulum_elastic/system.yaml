# example-robot-data's double pendulum with continuous joints (nq = 4, nv = 2): joint1
# actuated, joint2 passive with a torsional spring-damper. Both links point along +z at
# q = 0; the task hangs the pendulum down (joint1 near pi). Gravity on.
name: double_pendulum_elastic
robot: double_pendulum_continuous
gravity: [0.0, 0.0, -9.81]
actuated: [joint1]
passive:
  joint2: {stiffness: 2.0, damping: 0.01, rest: 0.0}   # c [N m/rad], d [N m s/rad]
outputs:
  # the tip of link 2 (0.2 m along its z axis): its horizontal y coordinate [m]
  tip: {frame: link2, offset: [0.0, 0.0, 0.2], components: [y]}
