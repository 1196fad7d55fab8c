# The Drawer-H task on the JACO2 with the cabinet far to the right (drawer_h_side for the EDAN-like
# arm): joint limits and reach cut the region (bench, Table II). The start pose is drawer_h_jaco2's,
# 0.40 m to the right with the cabinet (solved by IK at load).
# JACO2 (j2s7s300) copy of drawer_h.yaml with the scene moved 0.20 m toward the wheelchair (the JACO2
# reaches about 0.2 m less far forward than the EDAN-like arm; see mug_table_jaco2.yaml).
robot:
  model: package://sct_drake_models/jaco2/jaco2.urdf
  base_frame: j2s7s300_link_base
  mount_frame: wheelchair::arm_mount
  arm_joints: [j2s7s300_joint_1, j2s7s300_joint_2, j2s7s300_joint_3, j2s7s300_joint_4, j2s7s300_joint_5, j2s7s300_joint_6, j2s7s300_joint_7]
  end_effector_frame: jaco2_tcp
  hand_joints: [j2s7s300_joint_finger_1, j2s7s300_joint_finger_2, j2s7s300_joint_finger_3]
  # The KG-3: open at the fingers' lower limit (0 rad), closing toward 1.2 rad (the "Close" state of
  # Kinova's j2s7s300 MoveIt configuration); the thumb squeezes with the finger's 2 Nm effort
  # limit, each facing finger with half of it.
  hand_open: [0.0, 0.0, 0.0]
  hand_closed: [1.2, 1.2, 1.2]
  hand_squeeze: [2.0, 1.0, 1.0]
  start_pose: {xyz: [0.6002, -0.8500, 0.7205], rpy_deg: [-61.65, -89.95, -118.37]}
  # Joint roles (RobotSpec): the reach is measured from the shoulder pitch (joint 2); the bodies of
  # joints 6 and 7 (the last wrist link and the hand) follow the controlled EE and are not watched
  # by the controller-path verification; the JACO2 has no mount lever.
  shoulder_joint: j2s7s300_joint_2
  wrist_joints: [j2s7s300_joint_6, j2s7s300_joint_7]
  mount_joints: []
wheelchair_model: package://sct_drake_models/wheelchair/wheelchair.sdf
virtual_walls_model: package://sct_drake_models/wheelchair/virtual_walls.sdf
virtual_walls: true
plant_config:
  time_step: 0.004
objects:
  - id: drawer
    object_class: drawer_horizontal
    model: package://sct_drake_models/objects/drawer_cabinet.sdf
    pose: {xyz: [0.88, -0.85, 0.0], rpy_deg: [0, 0, 0]}
    fixed: true
