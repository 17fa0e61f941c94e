# The arms scripts/arms.py plans: per arm the robot (its example-robot-data name), the
# elastic joint, the output frame, a seed pose [rad] and a short path, as a user would
# set them; everything else the script derives (its docstring).
#
# path: [line, direction, length m] or [arc, radius m, angle deg, axis 1, axis 2]
# optional: locked (joint: value, rad or m), arm_joints (lock every joint but these: a
# humanoid's other limbs, at locked or 0 clipped into the URDF limits), pos (the position
# components held, default x, y, z: fewer on planar arms), offset (the tool point in the
# frame, m). Each arm is spelled out in full (the UR arms share one seed: elbow up,
# tool pointing down).

ur3:
  robot: ur3_robot
  elastic: elbow_joint
  frame: tool0
  seed:
    shoulder_lift_joint: -1.3
    elbow_joint: 1.6
    wrist_1_joint: -1.25
    wrist_2_joint: -1.5708
  path:
  - line
  - [0.0, 1.0, 0.0]
  - 0.1
ur5_shoulder:
  robot: ur5
  elastic: shoulder_lift_joint
  frame: tool0
  seed:
    shoulder_lift_joint: -1.3
    elbow_joint: 1.6
    wrist_1_joint: -1.25
    wrist_2_joint: -1.5708
  path:
  - line
  - [0.0, 1.0, 0.0]
  - 0.1
ur10_elbow:
  robot: ur10
  elastic: elbow_joint
  frame: tool0
  seed:
    shoulder_lift_joint: -1.3
    elbow_joint: 1.6
    wrist_1_joint: -1.25
    wrist_2_joint: -1.5708
  path:
  - arc
  - 0.1
  - 120.0
  - [1.0, 0.0, 0.0]
  - [0.0, 1.0, 0.0]
ur10_wrist:
  robot: ur10
  elastic: wrist_1_joint
  frame: tool0
  seed:
    shoulder_lift_joint: -1.3
    elbow_joint: 1.6
    wrist_1_joint: -1.25
    wrist_2_joint: -1.5708
  path:
  - line
  - [0.0, 0.0, 1.0]
  - 0.1
ur5_base:
  robot: ur5
  elastic: shoulder_pan_joint
  frame: tool0
  seed:
    shoulder_lift_joint: -1.3
    elbow_joint: 1.6
    wrist_1_joint: -1.25
    wrist_2_joint: -1.5708
  path:
  - line
  - [1.0, 0.0, 0.0]
  - 0.1
panda_elbow:
  robot: panda
  elastic: panda_joint4
  locked:
    panda_finger_joint1: 0.02
    panda_finger_joint2: 0.02
  frame: panda_hand_tcp
  seed:
    panda_joint2: -0.3
    panda_joint3: 0.6
    panda_joint4: -2.0
    panda_joint6: 1.9
    panda_joint7: 0.785
  path:
  - arc
  - 0.08
  - 150.0
  - [0.0, 1.0, 0.0]
  - [0.0, 0.0, 1.0]
kinova_wrist:
  robot: kinova
  elastic: j2s6s200_joint_5
  frame: j2s6s200_end_effector
  seed:
    j2s6s200_joint_1: 4.8
    j2s6s200_joint_2: 2.92
    j2s6s200_joint_3: 1.0
    j2s6s200_joint_4: 4.2
    j2s6s200_joint_5: 1.44
    j2s6s200_joint_6: 1.32
  path:
  - line
  - [0.0, 1.0, 0.0]
  - 0.1
z1_shoulder:
  robot: z1
  elastic: joint2
  locked:
    jointGripper: 0.0
  frame: gripperStator
  seed:
    joint2: 1.0
    joint3: -1.2
    joint4: 0.2
  path:
  - line
  - [-1.0, 0.0, 0.0]
  - 0.1
xarm7:
  robot: xarm7
  elastic: joint3
  frame: link_eef
  seed:
    joint2: 0.2
    joint4: 1.0
    joint6: 0.8
  path:
  - line
  - [0.0, 1.0, 0.0]
  - 0.15
z1:
  robot: z1
  elastic: joint3
  locked:
    jointGripper: 0.0
  frame: gripperStator
  seed:
    joint2: 1.0
    joint3: -1.2
    joint4: 0.2
  path:
  - line
  - [0.0, 1.0, 0.0]
  - 0.1
so100:
  robot: so100
  elastic: elbow_flex
  locked:
    gripper: 0.0
  frame: gripper
  seed:
    shoulder_lift: 1.5
    elbow_flex: -1.5
    wrist_flex: 0.5
  path:
  - line
  - [1.0, 0.0, 0.0]
  - 0.05
so101:
  robot: so101
  elastic: elbow_flex
  locked:
    gripper: 0.0
  frame: gripper_frame_link
  seed:
    shoulder_lift: -0.8
    elbow_flex: 0.8
    wrist_flex: 0.5
  path:
  - line
  - [0.0, 1.0, 0.0]
  - 0.05
kinova_shoulder:
  robot: kinova
  elastic: j2s6s200_joint_2
  frame: j2s6s200_end_effector
  seed:
    j2s6s200_joint_1: 4.8
    j2s6s200_joint_2: 2.92
    j2s6s200_joint_3: 1.0
    j2s6s200_joint_4: 4.2
    j2s6s200_joint_5: 1.44
    j2s6s200_joint_6: 1.32
  path:
  - line
  - [1.0, 0.0, 0.0]
  - 0.1
panda_shoulder:
  robot: panda
  elastic: panda_joint2
  locked:
    panda_finger_joint1: 0.02
    panda_finger_joint2: 0.02
  frame: panda_hand_tcp
  seed:
    panda_joint2: -0.3
    panda_joint3: 0.6
    panda_joint4: -2.0
    panda_joint6: 1.9
    panda_joint7: 0.785
  path:
  - line
  - [0.0, 0.0, -1.0]
  - 0.1
tiago_shoulder:
  robot: tiago_no_hand
  elastic: arm_2_joint
  locked:
    torso_lift_joint: 0.15
    head_1_joint: 0.0
    head_2_joint: 0.0
    wheel_left_joint: 0.0
    wheel_right_joint: 0.0
  frame: arm_tool_link
  seed:
    arm_1_joint: 0.2
    arm_2_joint: -0.3
    arm_4_joint: 1.5
    arm_6_joint: -1.0
  path:
  - line
  - [0.0, 0.0, 1.0]
  - 0.1
baxter_left_shoulder:
  robot: baxter
  elastic: left_s1
  locked:
    head_pan: 0.0
    l_gripper_l_finger_joint: 0.0
    l_gripper_r_finger_joint: 0.0
    right_s0: 0.0
    right_s1: 0.0
    right_e0: 0.0
    right_e1: 0.0
    right_w0: 0.0
    right_w1: 0.0
    right_w2: 0.0
    r_gripper_l_finger_joint: 0.0
    r_gripper_r_finger_joint: 0.0
  frame: left_gripper
  seed:
    left_s1: -0.5
    left_e1: 1.2
    left_w1: 0.8
  path:
  - line
  - [0.0, 0.0, 1.0]
  - 0.1
talos_left_arm:
  robot: talos_left_arm
  elastic: arm_left_2_joint
  locked:
    gripper_left_joint: 0.0
  frame: wrist_left_ft_tool_link
  seed:
    arm_left_2_joint: 0.3
    arm_left_4_joint: -1.2
  path:
  - line
  - [0.0, 0.0, 1.0]
  - 0.1
tiago_pro_shoulder:
  robot: tiago_pro
  arm_joints: [arm_left_1_joint, arm_left_2_joint, arm_left_3_joint, arm_left_4_joint, arm_left_5_joint,
    arm_left_6_joint, arm_left_7_joint]
  locked:
    torso_lift_joint: 0.2
  frame: arm_left_tool_link
  seed:
    arm_left_1_joint: 0.5
    arm_left_2_joint: -0.5
    arm_left_4_joint: -1.5
    arm_left_6_joint: 0.8
  elastic: arm_left_2_joint
  path:
  - arc
  - 0.08
  - 120.0
  - [0.0, 1.0, 0.0]
  - [0.0, 0.0, 1.0]
tiago_pro_shoulder_line:
  robot: tiago_pro
  arm_joints: [arm_left_1_joint, arm_left_2_joint, arm_left_3_joint, arm_left_4_joint, arm_left_5_joint,
    arm_left_6_joint, arm_left_7_joint]
  locked:
    torso_lift_joint: 0.2
  frame: arm_left_tool_link
  seed:
    arm_left_1_joint: 0.5
    arm_left_2_joint: -0.5
    arm_left_4_joint: -1.5
    arm_left_6_joint: 0.8
  elastic: arm_left_2_joint
  path:
  - line
  - [1.0, 0.0, 0.0]
  - 0.1
pr2_shoulder_x:
  robot: pr2
  arm_joints: [l_shoulder_pan_joint, l_shoulder_lift_joint, l_upper_arm_roll_joint, l_elbow_flex_joint,
    l_forearm_roll_joint, l_wrist_flex_joint, l_wrist_roll_joint]
  locked:
    torso_lift_joint: 0.1
  frame: l_gripper_tool_frame
  seed:
    l_shoulder_pan_joint: 0.5
    l_shoulder_lift_joint: 0.3
    l_upper_arm_roll_joint: 0.8
    l_elbow_flex_joint: -1.3
    l_wrist_flex_joint: -0.8
  elastic: l_shoulder_lift_joint
  path:
  - line
  - [1.0, 0.0, 0.0]
  - 0.06
pr2_shoulder_y:
  robot: pr2
  arm_joints: [l_shoulder_pan_joint, l_shoulder_lift_joint, l_upper_arm_roll_joint, l_elbow_flex_joint,
    l_forearm_roll_joint, l_wrist_flex_joint, l_wrist_roll_joint]
  locked:
    torso_lift_joint: 0.1
  frame: l_gripper_tool_frame
  seed:
    l_shoulder_pan_joint: 0.5
    l_shoulder_lift_joint: 0.3
    l_upper_arm_roll_joint: 0.8
    l_elbow_flex_joint: -1.3
    l_wrist_flex_joint: -0.8
  elastic: l_shoulder_lift_joint
  path:
  - line
  - [0.0, 1.0, 0.0]
  - 0.06
icub_shoulder_roll:
  robot: icub
  arm_joints: [l_shoulder_pitch, l_shoulder_roll, l_shoulder_yaw, l_elbow, l_wrist_prosup, l_wrist_pitch,
    l_wrist_yaw]
  frame: l_hand
  seed:
    l_shoulder_pitch: -0.6
    l_shoulder_roll: 0.5
    l_shoulder_yaw: 0.3
    l_elbow: 1.2
    l_wrist_pitch: -0.3
  elastic: l_shoulder_roll
  path:
  - line
  - [0.0, 0.0, 1.0]
  - 0.05
romeo_shoulder:
  robot: romeo
  arm_joints: [LShoulderPitch, LShoulderYaw, LElbowRoll, LElbowYaw, LWristRoll, LWristYaw, LWristPitch]
  frame: l_wrist
  seed:
    LShoulderPitch: 0.8
    LShoulderYaw: 0.3
    LElbowRoll: -0.3
    LElbowYaw: -1.2
    LWristRoll: -0.5
  elastic: LShoulderPitch
  path:
  - line
  - [0.0, 0.0, 1.0]
  - 0.08
g1_shoulder:
  robot: g1_29dof_rev_1_0
  arm_joints: [left_shoulder_pitch_joint, left_shoulder_roll_joint, left_shoulder_yaw_joint, left_elbow_joint,
    left_wrist_roll_joint, left_wrist_pitch_joint, left_wrist_yaw_joint]
  frame: left_rubber_hand
  seed:
    left_shoulder_pitch_joint: -0.5
    left_shoulder_roll_joint: 0.7
    left_shoulder_yaw_joint: 1.55
    left_elbow_joint: -0.26
    left_wrist_pitch_joint: 0.15
  elastic: left_shoulder_pitch_joint
  path:
  - arc
  - 0.06
  - 120.0
  - [1.0, 0.0, 0.0]
  - [0.0, 0.0, 1.0]
g1_elbow:
  robot: g1_29dof_rev_1_0
  arm_joints: [left_shoulder_pitch_joint, left_shoulder_roll_joint, left_shoulder_yaw_joint, left_elbow_joint,
    left_wrist_roll_joint, left_wrist_pitch_joint, left_wrist_yaw_joint]
  frame: left_rubber_hand
  seed:
    left_shoulder_pitch_joint: -0.5
    left_shoulder_roll_joint: 0.7
    left_shoulder_yaw_joint: 1.55
    left_elbow_joint: -0.26
    left_wrist_pitch_joint: 0.15
  elastic: left_elbow_joint
  path:
  - line
  - [-1.0, 0.0, 0.0]
  - 0.06
finger_edu:
  robot: finger_edu
  elastic: finger_upper_to_middle_joint
  frame: finger_tip_link
  pos: [x, y]
  seed:
    finger_upper_to_middle_joint: 0.6
    finger_middle_to_lower_joint: -1.2
  path:
  - line
  - [0.0, 1.0]
  - 0.05
twodofs:
  robot: TwoDofs
  elastic: J2
  frame: Tip
  pos: [y]
  seed:
    J1: 0.3
    J2: 1.2
  path:
  - line
  - [-1.0]
  - 0.05
double_pendulum:
  robot: double_pendulum
  elastic: joint2
  frame: link2
  offset: [0.0, 0.0, 0.2]
  pos: [y]
  seed:
    joint1: 2.8
    joint2: 0.5
  path:
  - line
  - [1.0]
  - 0.05
# other joints elastic on the arms above (docs/any-urdf.md, "Other joints elastic")
ur10_shoulder_z:
  robot: ur10
  elastic: shoulder_lift_joint
  frame: tool0
  seed:
    shoulder_lift_joint: -1.3
    elbow_joint: 1.6
    wrist_1_joint: -1.25
    wrist_2_joint: -1.5708
  path:
  - line
  - [0.0, 0.0, 1.0]
  - 0.15
panda_wrist6:
  robot: panda
  elastic: panda_joint6
  locked:
    panda_finger_joint1: 0.02
    panda_finger_joint2: 0.02
  frame: panda_hand_tcp
  seed:
    panda_joint2: -0.3
    panda_joint3: 0.6
    panda_joint4: -2.0
    panda_joint6: 1.9
    panda_joint7: 0.785
  path:
  - line
  - [1.0, 0.0, 0.0]
  - 0.1
kinova_j4:
  robot: kinova
  elastic: j2s6s200_joint_4
  frame: j2s6s200_end_effector
  seed:
    j2s6s200_joint_1: 4.8
    j2s6s200_joint_2: 2.92
    j2s6s200_joint_3: 1.0
    j2s6s200_joint_4: 4.2
    j2s6s200_joint_5: 1.44
    j2s6s200_joint_6: 1.32
  path:
  - line
  - [0.0, 0.0, 1.0]
  - 0.1
z1_j5:
  robot: z1
  elastic: joint5
  locked:
    jointGripper: 0.0
  frame: gripperStator
  seed:
    joint2: 1.0
    joint3: -1.2
    joint4: 0.2
  path:
  - line
  - [0.0, 0.0, 1.0]
  - 0.08
