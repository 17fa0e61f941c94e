# xArm7 with an elastic joint 3 (see system.yaml): the tool moves 0.15 m along +y in 1 s
# with the full orientation held; quintic law, 0.3 s pre- and post-actuation (the zero
# dynamics is a saddle, -91 / +220 1/s at the start, -85 / +185 1/s at the end).
# Default settings otherwise.
name: xarm7_elastic_line
system: system.yaml
horizon: {pre: 0.3, motion: 1.0, post: 0.3, nodes: 64}
time_law: quintic
paths:
  tool: {type: line, start: [0.485352840367127, 2.3527462678977174e-06, 0.2637024165394254],
         end: [0.485352840367127, 0.1500023527462679, 0.2637024165394254]}
  tool_rot: {type: hold, point: [0.0, 0.0, 0.0]}
objective:
  - {type: passive_motion, joints: [joint3], weight: 1.0}
initial_guess:
  seed: {joint2: 0.2, joint4: 1.0, joint6: 0.8}   # [rad]
# at rest in the static equilibrium at the start, joint 3 at rest at the end (the end's
# zero dynamics has an unstable mode, which a free last state would use; docs/any-urdf.md)
rest: {start: all, end: passive}
