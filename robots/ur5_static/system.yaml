# UR5 from example-robot-data with the elbow passive and elastic (an elastic transmission
# whose motor is switched off), gravity on. The spring is relaxed at 1.6 rad; gravity
# deflects it. No hand-computed rest: the initial guess solves the inverse kinematics and
# the elbow's statics K (q - rest) = -g(q) together, so the start and end poses are static
# equilibria (ffplanner/transcription/guess.py). 'actuated' is left out: every joint not passive is.
name: ur5_static
robot: ur5                     # example-robot-data ur_description/urdf/ur5_robot.urdf
gravity: [0.0, 0.0, -9.81]
passive:
  elbow_joint: {stiffness: 300.0, damping: 2.0, rest: 1.6}   # c [N m/rad], d [N m s/rad], rad
outputs:
  tool: {frame: tool0, components: [x, y, z]}                  # tool position [m]
  # orientation held about the tool's y and z axes [rad] (5 actuators: 5 servo components)
  tool_rot: {frame: tool0, kind: orientation, components: [y, z],
             reference_rpy: [2.5207963268063942, -2.9878419831597114e-06, -1.570794190153604]}
