# Four-bar linkage: one actuator (the crank), output = x of a point on the coupler.
name: fourbar
urdf: robot.urdf
gravity: [0.0, -9.81, 0.0]
plane: xy
actuated: [crank]
passive:
  coupler_joint: {}
  rocker: {damping: 0.05}
closures:
  - {name: loop, frames: [coupler_end, rocker_end], type: planar_point}
outputs:
  point: {frame: coupler_point, components: [x]}
