# Redundant Panda (see system.yaml): the tool centre point moves 0.1 m along -z in 1 s
# (quintic law, 0.3 s pre- and post-actuation). 6 actuators, 3 output components: the
# control_effort term weighs the free directions (without it the task is refused with
# the counts). Default settings otherwise.
name: panda_redundant_line
system: system.yaml
horizon: {pre: 0.3, motion: 1.0, post: 0.3, nodes: 80}
time_law: quintic
paths:
  hand: {type: line, start: [0.4160414, 0.30070472, 0.47539075],
         end: [0.4160414, 0.30070472, 0.37539075]}
objective:
  - {type: passive_motion, joints: [panda_joint3], weight: 1.0}
  - {type: control_effort, weight: 1.0e-4}                      # [1/N^2 s]
  - {type: posture, weight: 1.0, reference: seed}               # [1/rad^2 s]
initial_guess:
  # the start pose's branch [rad]
  seed: {panda_joint1: 0.0, panda_joint2: -0.3, panda_joint3: 0.6, panda_joint4: -2.0,
         panda_joint5: 0.0, panda_joint6: 1.9, panda_joint7: 0.785}
# at rest at both ends (all velocities zero): without it the free redundant motion starts
# and ends moving (joint 7 at 8.8 and 11 rad/s; docs/any-urdf.md)
rest: {start: all, end: all}
