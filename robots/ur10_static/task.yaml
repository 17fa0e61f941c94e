# UR10 with a passive elastic elbow under gravity (see system.yaml): the tool follows a
# 0.2 m straight line along +y in 1 s with its orientation held about two axes; quintic
# law, 0.3 s pre- and 1.2 s post-actuation (the zero dynamics at the end is a lightly
# damped oscillation, -4.3 ± 35.7j 1/s: 5 time constants are 1.17 s; with 0.3 s and the
# rest rows below the SQP fails at 60, 119 and 237 nodes); at rest in the static
# equilibrium at the start, the elbow at rest at the end (as robots/ur5_static).
# Default settings otherwise.
name: ur10_static_line
system: system.yaml
horizon: {pre: 0.3, motion: 1.0, post: 1.2, nodes: 100}
time_law: quintic
paths:
  tool: {type: line, start: [0.75093, 0.16394, 0.40557], end: [0.75093, 0.36394, 0.40557]}
  tool_rot: {type: hold, point: [0.0, 0.0]}
objective:
  - {type: passive_motion, joints: [elbow_joint], weight: 1.0}
initial_guess:
  # the inverse-kinematics branch [rad]
  seed: {shoulder_lift_joint: -1.3, elbow_joint: 1.6, wrist_1_joint: -1.25, wrist_2_joint: -1.5708}
rest: {start: all, end: passive}
