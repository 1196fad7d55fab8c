# The Drawer-V task (sec. VI-A): pulling a vertical bar with no mass and no collision geometry.
robot:
  model: package://sct_drake_models/edan/edan.urdf
  base_frame: edan_mount
  mount_frame: wheelchair::arm_mount
  arm_joints: [edan_joint_0, edan_joint_1, edan_joint_2, edan_joint_3, edan_joint_4, edan_joint_5, edan_joint_6, edan_joint_7]
  end_effector_frame: edan_tcp
  hand_joints: [edan_thumb_joint, edan_finger_a_joint, edan_finger_b_joint]
  hand_open: [-0.35, -0.35, -0.35]
  hand_closed: [0.9, 0.9, 0.9]
  hand_squeeze: [4.0, 2.0, 2.0]
  start_configuration: [-0.846, 0.858, 0.661, 0.088, 1.773, 0.106, -0.868, 1.448]
  # Joint roles (RobotSpec): the reach is measured from the shoulder pitch; the wrist and the
  # mount lever are not watched by the controller-path verification.
  shoulder_joint: edan_joint_2
  wrist_joints: [edan_joint_6, edan_joint_7]
  mount_joints: [edan_joint_0]
wheelchair_model: package://sct_drake_models/wheelchair/wheelchair.sdf
virtual_walls_model: package://sct_drake_models/wheelchair/virtual_walls.sdf
virtual_walls: true
plant_config:
  time_step: 0.004
objects:
  - id: bar
    object_class: drawer_vertical
    model: package://sct_drake_models/objects/vertical_bar.sdf
    pose: {xyz: [1.00, -0.45, 0.85], rpy_deg: [0, 0, 0]}
    fixed: true
