# UR5 with a passive elastic elbow, gravity on: the tool follows a 0.2 m straight line
# (along +y) in 1 s with its orientation held about two axes (see system.yaml);
# quintic law, 0.3 s pre- and post-actuation.
name: ur5_elastic_line
system: system.yaml
horizon: {pre: 0.3, motion: 1.0, post: 0.3, nodes: 60}
time_law: quintic
paths:
  tool: {type: line, start: [0.51753, 0.10915, 0.26075], end: [0.51753, 0.30915, 0.26075]}
  tool_rot: {type: hold, point: [0.0, 0.0]}
objective:
  - {type: passive_motion, joints: [elbow_joint], weight: 1.0}
scheme: {type: generalized-alpha, rho_inf: 0.5}
regularization: {control: 1.0e-8, consistent_start: true}
initial_guess:
  seed: {shoulder_lift_joint: -1.3, elbow_joint: 1.6, wrist_1_joint: -1.25, wrist_2_joint: -1.5708}
solver: {max_iterations: 50, tol_constraint: 1.0e-10, tol_stationarity: 1.0e-7}
