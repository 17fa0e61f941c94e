# The coupler point's x moves 0.15 m to the right in 1 s (quintic), 0.2 s held before and after.
name: fourbar
system: system.yaml
horizon: {pre: 0.2, motion: 1.0, post: 0.2, nodes: 60}
time_law: quintic
paths:
  point: {type: line, start: [0.38], end: [0.53]}
objective:
  - {type: control_effort, weight: 1.0e-3}
scheme: {type: generalized-alpha, rho_inf: 0.5}
initial_guess:
  seed: {crank: 1.5708, coupler_joint: -1.1638, rocker: 1.6731}   # crank up, loop assembled
