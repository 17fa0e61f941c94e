# UR10 from example-robot-data with the elbow passive and elastic, gravity on: an unseen
# robot for the any-URDF checks, set up like robots/ur5_static and nothing tuned to it.
# The spring is relaxed at 1.6 rad; gravity (33 N m on the elbow at the start) deflects
# it, and the initial guess finds the deflected static equilibria at the start and end.
# 'actuated' is left out: every joint not passive is.
name: ur10_static
robot: ur10                    # example-robot-data ur_description/urdf/ur10_robot.urdf
gravity: [0.0, 0.0, -9.81]
passive:
  elbow_joint: {stiffness: 1500.0, damping: 10.0, rest: 1.6}   # c [N m/rad], d [N m s/rad], rad
outputs:
  tool: {frame: tool0, components: [x, y, z]}                  # tool position [m]
  # orientation held about the tool's y and z axes [rad] (5 actuators: 5 servo components)
  tool_rot: {frame: tool0, kind: orientation, components: [y, z],
             reference_rpy: [2.520796326806394, -2.9878419831597114e-06, -1.570794190153604]}
