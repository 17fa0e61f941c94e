# Z1 with an elastic elbow under gravity (see system.yaml): the gripper moves 0.1 m along
# +y in 1 s with its orientation held about two axes; quintic law, 0.3 s pre- and
# post-actuation (the zero dynamics is -35 +/- 100j 1/s at both ends: 5 time constants
# are 0.16 s). Default settings otherwise.
name: z1_elastic_line
system: system.yaml
horizon: {pre: 0.3, motion: 1.0, post: 0.3, nodes: 64}
time_law: quintic
paths:
  tool: {type: line, start: [0.18342455506022326, 0.0, 0.49718855373303783],
         end: [0.18342455506022326, 0.1, 0.49718855373303783]}
  tool_rot: {type: hold, point: [0.0, 0.0]}
objective:
  - {type: passive_motion, joints: [joint3], weight: 1.0}
initial_guess:
  seed: {joint2: 1.0, joint3: -1.2, joint4: 0.2}   # [rad]
# at rest in the static equilibrium at the start; the end needs no row: the zero dynamics
# there has no unstable mode, the elbow's motion decays by itself (with 'end: passive' the
# rows are nearly singular; docs/any-urdf.md). Without it the plan starts at 7.1 rad/s.
rest: {start: all}
