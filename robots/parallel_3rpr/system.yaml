# Reconstructed 3-RPR parallel manipulator (paper §3.2, Table 2); assumptions in README.md.
name: parallel_3rpr
urdf: robot.urdf
gravity: [0.0, 0.0, 0.0]          # horizontal plane
plane: xy
actuated: [base1, base2, base3]   # u = (T1, T2, T3) [N m]
passive:
  slide1: {}                      # prismatic joints: passive, no spring
  slide2: {}
  slide3: {}
  vertex1: {}                     # revolute at plate vertex 1 (tree joint)
  spring2: {stiffness: 100.0, damping: 7.0, rest: 0.0}   # beta: c [N m/rad], d [N m s/rad]
closures:                         # revolutes at plate vertices 2 and 3 (point coincidence in the plane)
  - {name: vertex2, frames: [rod2_end, plate_vertex2], type: planar_point}
  - {name: vertex3, frames: [piston3_end, plate_vertex3], type: planar_point}
outputs:
  plate: {frame: plate_center, components: [x, y]}                 # [m]
  plate_angle: {frame: plate_center, kind: orientation, components: [z]}   # [rad]
