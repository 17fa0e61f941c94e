# Flexible link, n = 16 rigid finite elements (ffplanner.model.flexible): EI = 10 N m^2, L = 1 m, m = 1 kg, base hub, planar bending, beta = 0.000908179 s.
name: flexible_hub
urdf: robot.urdf
gravity: [0.0, 0.0, 0.0]
plane: xy
actuated: [hub]
passive:
  flex1: {stiffness: 160, damping: 0.145308647617, rest: 0.0}
  flex2: {stiffness: 160, damping: 0.145308647617, rest: 0.0}
  flex3: {stiffness: 160, damping: 0.145308647617, rest: 0.0}
  flex4: {stiffness: 160, damping: 0.145308647617, rest: 0.0}
  flex5: {stiffness: 160, damping: 0.145308647617, rest: 0.0}
  flex6: {stiffness: 160, damping: 0.145308647617, rest: 0.0}
  flex7: {stiffness: 160, damping: 0.145308647617, rest: 0.0}
  flex8: {stiffness: 160, damping: 0.145308647617, rest: 0.0}
  flex9: {stiffness: 160, damping: 0.145308647617, rest: 0.0}
  flex10: {stiffness: 160, damping: 0.145308647617, rest: 0.0}
  flex11: {stiffness: 160, damping: 0.145308647617, rest: 0.0}
  flex12: {stiffness: 160, damping: 0.145308647617, rest: 0.0}
  flex13: {stiffness: 160, damping: 0.145308647617, rest: 0.0}
  flex14: {stiffness: 160, damping: 0.145308647617, rest: 0.0}
  flex15: {stiffness: 160, damping: 0.145308647617, rest: 0.0}
  flex16: {stiffness: 160, damping: 0.145308647617, rest: 0.0}
outputs:
  tip: {frame: tip, components: [x]}
