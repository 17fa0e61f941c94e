# UFactory xArm7 from example-robot-data with joint 3 (the upper-arm roll) passive and
# elastic, gravity on: an unseen arm for the any-URDF checks, set up by scripts/arms.py
# and nothing tuned to it. The spring is relaxed at 0 rad; c is the larger of
# |g| / 0.05 rad and a 5 Hz joint mode (here the mode: gravity loads the roll joint by
# 0.1 N m only), d 10 % of that mode's critical damping. Six actuators hold the full
# pose. (The elbow, joint 4, cannot be the elastic one: with it passive the other six
# cannot change the shoulder-wrist distance, and the guess reports the rank loss.)
name: xarm7_elastic
robot: xarm7                   # example-robot-data xarm_description/urdf/xarm7.urdf
gravity: [0.0, 0.0, -9.81]
passive:
  joint3: {stiffness: 560.0, damping: 3.6, rest: 0.0}   # c [N m/rad], d [N m s/rad], rad
outputs:
  tool: {frame: link_eef, components: [x, y, z]}                 # [m]
  # the full orientation [rad] (R_ref = the start orientation)
  tool_rot: {frame: link_eef, kind: orientation, components: [x, y, z],
             reference_rpy: [-3.1415876817356083, -3.217920374609659e-11, 3.810485708718828e-06]}
