# Kinova Jaco 2 j2s6s200 (6 DOF, 2 fingers fixed in the URDF) from example-robot-data
# with joint 3 (the elbow) passive and elastic, gravity on. Joints 1, 4 and 6 are
# continuous (nq = 9, nv = 6). The URDF and its meshes come from the installed
# example-robot-data package (ffplanner.model.robots).
name: kinova_elastic
robot: kinova                  # example-robot-data kinova_description/robots/kinova.urdf
gravity: [0.0, 0.0, -9.81]
actuated: [j2s6s200_joint_1, j2s6s200_joint_2, j2s6s200_joint_4, j2s6s200_joint_5,
           j2s6s200_joint_6]
passive:
  # c [N m/rad], d [N m s/rad]; rest chosen so that the start pose (Kinova's home pose,
  # joint 3 at 1.0 rad) is a static equilibrium under gravity:
  # rest = 1.0 + 5.349596/300 (gravity torque g_3(q_home) = +5.349596 N m)
  j2s6s200_joint_3: {stiffness: 300.0, damping: 1.0, rest: 1.017832}
outputs:
  hand: {frame: j2s6s200_end_effector, components: [x, y, z]}      # hand position [m]
  # orientation held about the hand's x and z axes: rotation vector of R_ref^T R [rad]
  # (R_ref = the home orientation). With 5 actuators only 5 outputs can be
  # servo-constrained; the tilt about the hand y axis is left free. (Joint 6 spins the
  # hand about its x axis: holding the tilts about y and z instead is singular, joint 6
  # would move no output.)
  hand_rot: {frame: j2s6s200_end_effector, kind: orientation, components: [x, z],
             reference_rpy: [-0.20286119, 0.42477089, -1.98100974]}
