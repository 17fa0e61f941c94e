# Franka Emika Panda from example-robot-data (7 arm joints + 2 prismatic finger joints)
# with joint 3 passive and elastic, gravity on. The URDF and its meshes come from the
# installed example-robot-data package (ffplanner.model.robots); both of its Panda URDFs
# (panda, panda_collision) have the fingers, and a system file cannot lock joints, so the
# fingers are actuated and held at 0.02 m by two outputs (see task.yaml).
name: panda_elastic
robot: panda                   # example-robot-data panda_description/urdf/panda.urdf
gravity: [0.0, 0.0, -9.81]
actuated: [panda_joint1, panda_joint2, panda_joint4, panda_joint5, panda_joint6,
           panda_joint7, panda_finger_joint1, panda_finger_joint2]
passive:
  # c [N m/rad], d [N m s/rad]; rest chosen so that the start pose (joint 3 at 0.6 rad,
  # see task.yaml) is a static equilibrium under gravity:
  # rest = 0.6 - 5.176619/300 (gravity torque g_3(q_start) = -5.176619 N m)
  panda_joint3: {stiffness: 300.0, damping: 2.0, rest: 0.582745}
outputs:
  hand: {frame: panda_hand_tcp, components: [x, y, z]}          # tool centre point [m]
  # the full orientation: rotation vector of R_ref^T R [rad] (R_ref = the start
  # orientation); 6 arm actuators hold the full pose
  hand_rot: {frame: panda_hand_tcp, kind: orientation, components: [x, y, z],
             reference_rpy: [2.97201978, -0.14778121, 0.60449304]}
  # finger positions across the hand [m] (= the finger joints, held by their actuators)
  finger_left: {frame: panda_leftfinger, components: [y], relative_to: panda_hand}
  finger_right: {frame: panda_rightfinger, components: [y], relative_to: panda_hand}
