# UR5 with a passive elastic elbow under gravity, starting and ending in static
# equilibrium (the spring deflected by gravity, found by the guess): the tool follows a
# 0.2 m straight line along +y in 1 s with its orientation held about two axes; quintic
# law, 0.3 s pre- and post-actuation. Default settings otherwise.
name: ur5_static_line
system: system.yaml
horizon: {pre: 0.3, motion: 1.0, post: 0.3, nodes: 60}
time_law: quintic
paths:
  tool: {type: line, start: [0.51753, 0.10915, 0.26075], end: [0.51753, 0.30915, 0.26075]}
  tool_rot: {type: hold, point: [0.0, 0.0]}
objective:
  - {type: passive_motion, joints: [elbow_joint], weight: 1.0}
initial_guess:
  # the inverse-kinematics branch [rad]
  seed: {shoulder_lift_joint: -1.3, elbow_joint: 1.6, wrist_1_joint: -1.25, wrist_2_joint: -1.5708}
# at rest in the static equilibrium at the start (all velocities zero; the pose is then the
# guess's equilibrium), the elbow at rest at the end; without it the free first and last
# states leave the equilibrium (0.28 rad on wrist 1, 6.4 rad/s) to lower the elbow's
# gravity deflection for a few nodes (docs/any-urdf.md)
rest: {start: all, end: passive}
