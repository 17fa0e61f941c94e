# The hanging elastic double pendulum (continuous joints): the tip moves 5 cm sideways
# in 1 s (quintic law); 0.5 s pre- and post-actuation.
name: double_pendulum_elastic_swing
system: system.yaml
horizon: {pre: 0.5, motion: 1.0, post: 0.5, nodes: 60}
time_law: quintic
paths:
  tip: {type: line, start: [0.0], end: [0.05]}
objective:
  - {type: passive_motion, joints: [joint2], weight: 1.0}
scheme: {type: generalized-alpha, rho_inf: 0.5}
regularization: {control: 1.0e-8, consistent_start: true}
initial_guess:
  seed: {joint1: 3.141592653589793}     # hanging down
solver: {max_iterations: 50, tol_constraint: 1.0e-10, tol_stationarity: 1.0e-7}
