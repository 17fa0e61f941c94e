# Unitree Z1 from example-robot-data with the elbow (joint3) passive and elastic, gravity
# on: an unseen arm for the any-URDF checks, set up by scripts/arms.py and nothing tuned
# to it. The spring is relaxed at the seed's -1.2 rad; gravity (7.6 N m on the elbow)
# deflects it and the initial guess finds the static equilibria. c is the larger of
# |g| / 0.05 rad and a 5 Hz joint mode, d 10 % of that mode's critical damping. The
# gripper joint is locked; the link 'gripperStator' shares its name with a fixed joint
# (the output is the link). 'actuated' is left out: every joint neither passive nor
# locked is (5 actuators).
name: z1_elastic
robot: z1                      # example-robot-data z1_description/urdf/z1.urdf
gravity: [0.0, 0.0, -9.81]
locked: {jointGripper: 0.0}    # [rad]
passive:
  joint3: {stiffness: 290.0, damping: 1.8, rest: -1.2}   # c [N m/rad], d [N m s/rad], rad
outputs:
  tool: {frame: gripperStator, components: [x, y, z]}           # [m]
  # orientation held about the start orientation's x and z axes [rad] (5 actuators: 5
  # servo components; x and z are the best-conditioned pair at the seed)
  tool_rot: {frame: gripperStator, kind: orientation, components: [x, z],
             reference_rpy: [0.0, 0.0, 0.0]}
