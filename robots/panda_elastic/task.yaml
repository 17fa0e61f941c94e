# Panda with a passive elastic joint 3, gravity on, from a gravity-loaded start pose:
# the tool centre point moves 0.1 m along -z in 1 s with the full orientation held and
# the fingers held half open; quintic law, 0.3 s pre- and post-actuation.
name: panda_elastic_pose
system: system.yaml
horizon: {pre: 0.3, motion: 1.0, post: 0.3, nodes: 80}
time_law: quintic
paths:
  hand: {type: line, start: [0.4160414, 0.30070472, 0.47539075],
         end: [0.4160414, 0.30070472, 0.37539075]}
  hand_rot: {type: hold, point: [0.0, 0.0, 0.0]}
  finger_left: {type: hold, point: [0.02]}
  finger_right: {type: hold, point: [-0.02]}
objective:
  - {type: passive_motion, joints: [panda_joint3], weight: 1.0}
scheme: {type: generalized-alpha, rho_inf: 0.5}
regularization: {control: 1.0e-8, consistent_start: true}
initial_guess:
  # the start pose [rad, m]
  seed: {panda_joint1: 0.0, panda_joint2: -0.3, panda_joint3: 0.6, panda_joint4: -2.0,
         panda_joint5: 0.0, panda_joint6: 1.9, panda_joint7: 0.785,
         panda_finger_joint1: 0.02, panda_finger_joint2: 0.02}
# at rest in the static equilibrium at the start (all velocities zero); the end needs no row:
# the zero dynamics there decays (with end: passive the rows are nearly singular); without
# it the plan starts moving (docs/any-urdf.md, "Arms of example-robot-data")
rest: {start: all}
