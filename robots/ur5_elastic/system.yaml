# UR5 from example-robot-data with the elbow passive and elastic (an elastic
# transmission whose motor is switched off), gravity on. The URDF and its meshes come
# from the installed example-robot-data package (ffplanner.model.robots).
name: ur5_elastic
robot: ur5                     # example-robot-data ur_description/urdf/ur5_robot.urdf
gravity: [0.0, 0.0, -9.81]
actuated: [shoulder_pan_joint, shoulder_lift_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
passive:
  # c [N m/rad], d [N m s/rad]; rest chosen so that the start pose (elbow 1.6 rad) is a
  # static equilibrium under gravity: rest = 1.6 - 15.125/300 (gravity torque -15.125 N m)
  elbow_joint: {stiffness: 300.0, damping: 2.0, rest: 1.549583}
outputs:
  tool: {frame: tool0, components: [x, y, z]}                  # tool position [m]
  # orientation held about the tool's y and z axes: rotation vector of R_ref^T R [rad]
  # (R_ref = the start orientation). With 5 actuators only 5 outputs can be
  # servo-constrained; the rotation about the tool x axis is left free (holding the
  # tilts about x and y instead is singular: wrist_3 spins the tool about z and would
  # then move no output)
  tool_rot: {frame: tool0, kind: orientation, components: [y, z],
             reference_rpy: [2.5207963268063942, -2.9878419831597114e-06, -1.570794190153604]}
