# The serial reference case (the paper's §3.1): cart from -1 m to +1 m, tip along the upper
# half circle of centre (0, -1.5) m and radius 1 m, quintic law over 1.5 s after 0.2 s
# of pre-actuation, 0.3 s of post-actuation.
name: serial_cart
system: system.yaml
horizon: {pre: 0.2, motion: 1.5, post: 0.3, nodes: 100}
time_law: quintic
paths:
  cart: {type: line, start: [-1.0], end: [1.0]}
  tip: {type: arc, center: [0.0, -1.5], radius: 1.0, start_angle: 180.0, end_angle: 0.0}
objective:
  - {type: passive_motion, joints: [joint3], weight: 1.0}   # J = sum_{k<N} h beta_k^2
scheme: {type: generalized-alpha, rho_inf: 0.5}
formulation: minimal
# the paper's well-posedness measures (also the benchmark peers'): ε Σ h ‖u‖² and no
# acceleration term, which this case's slow zero dynamics do not need
regularization: {control: 1.0e-8, acceleration: 0.0, consistent_start: true}
initial_guess:
  seed: {joint1: -0.7, joint2: 1.4}   # elbow (joint 2) on the -x side of the line cart -> tip
solver: {max_iterations: 50, tol_constraint: 1.0e-10, tol_stationarity: 1.0e-7}
