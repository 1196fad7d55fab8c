# The Mug task (paper sec. VI-B): a mug on a table in front of the wheelchair, the hand near it.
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
  start_configuration: [-0.846, 0.847, 0.536, 0.106, 1.892, 0.12, -0.863, 1.438]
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
  - id: table
    object_class: table
    model: package://sct_drake_models/objects/table.sdf
    pose: {xyz: [1.25, -0.45, 0.0], rpy_deg: [0, 0, 0]}
    fixed: true
  - id: mug
    object_class: mug
    model: package://sct_drake_models/objects/mug.sdf
    pose: {xyz: [1.05, -0.42, 0.72], rpy_deg: [0, 0, 0]}
