# The serial reference task with actuator limits and rest conditions (docs/any-urdf.md).
# With as many outputs as actuators the controls in the middle of the motion are fixed
# by the path; limits can only bite near the horizon ends. Here joint 2's torque is held
# to 0.02 N m during the first 0.05 s of pre-actuation (the free solution reaches
# 0.10 N m there), the URDF effort limits apply to everything else, and the passive
# joint is at rest at both ends.
name: serial_cart_limits
system: system.yaml
horizon: {pre: 0.2, motion: 1.5, post: 0.3, nodes: 100}
time_law: quintic
paths:
  cart: {type: line, start: [-1.0], end: [1.0]}
  tip: {type: arc, center: [0.0, -1.5], radius: 1.0, start_angle: 180.0, end_angle: 0.0}
objective:
  - {type: passive_motion, joints: [joint3], weight: 1.0}
scheme: {type: generalized-alpha, rho_inf: 0.5}
# the paper's well-posedness measures only, as robots/serial_cart/task.yaml
regularization: {control: 1.0e-8, acceleration: 0.0, consistent_start: true}
limits:
  effort:
    joint2: {bound: 0.02, during: [0.0, 0.05]}
  from_urdf: [effort]
rest: {start: true, end: true, coordinates: passive}
initial_guess:
  seed: {joint1: -0.7, joint2: 1.4}
solver: {max_iterations: 50, tol_constraint: 1.0e-10, tol_stationarity: 1.0e-7}
