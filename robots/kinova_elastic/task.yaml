# Kinova j2s6s200 with a passive elastic elbow (joint 3), gravity on: the hand follows a
# 3-D circular arc (r = 0.1 m, 120 degrees, in the plane spanned by x and (0, 0.6, 0.8))
# in 1 s with two orientation components held (see system.yaml); quintic law, 0.3 s
# pre- and post-actuation.
name: kinova_elastic_arc
system: system.yaml
horizon: {pre: 0.3, motion: 1.0, post: 0.3, nodes: 80}
time_law: quintic
paths:
  # starts at the home hand position (0.10641, -0.22830, 0.46035) = center - r e1
  hand: {type: arc, center: [0.20641016, -0.22830098, 0.46035475], radius: 0.1,
         start_angle: 180.0, end_angle: 60.0, axes: [[1.0, 0.0, 0.0], [0.0, 0.6, 0.8]]}
  hand_rot: {type: hold, point: [0.0, 0.0]}
objective:
  - {type: passive_motion, joints: [j2s6s200_joint_3], weight: 1.0}
scheme: {type: generalized-alpha, rho_inf: 0.5}
regularization: {control: 1.0e-8, consistent_start: true}
initial_guess:
  # Kinova's home pose [rad]
  seed: {j2s6s200_joint_1: 4.80, j2s6s200_joint_2: 2.92, j2s6s200_joint_3: 1.00,
         j2s6s200_joint_4: 4.20, j2s6s200_joint_5: 1.44, j2s6s200_joint_6: 1.32}
# at rest in the static equilibrium at the start (all velocities zero); the end needs no row:
# the zero dynamics there decays (with end: passive the rows are nearly singular); without
# it the plan starts moving (docs/any-urdf.md, "Arms of example-robot-data")
rest: {start: all}
