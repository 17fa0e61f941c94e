# Paper §3.2: plate centre along a half circle of radius 0.1 m from (0, 0) through
# (0.1, 0.1) to (0.2, 0) in 2.0 s (quintic), orientation held at 0, 0.75 s pre and post.
name: parallel_3rpr
system: system.yaml
horizon: {pre: 0.75, motion: 2.0, post: 0.75, nodes: 70}
time_law: quintic
paths:
  plate: {type: arc, center: [0.1, 0.0], radius: 0.1, start_angle: 180.0, end_angle: 0.0}
  plate_angle: {type: hold, point: [0.0]}
objective:
  - {type: passive_motion, joints: [spring2], weight: 1.0}   # J = sum_{k<N} h beta_k^2
scheme: {type: generalized-alpha, rho_inf: 0.0}
formulation: minimal
