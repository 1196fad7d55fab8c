# The Mug task with a person's forearm reaching across the approach (issue 15: re-check while
# active). The hand starts 0.30 m back from the entry, so the SCT activates 0.25 m from it and the
# approach is long; from the start a forearm moves across at 0.1 m/s from the right, its fingers
# reach the hand's path at 1.8 s (the SCT is active from 1.2 s) halfway along the approach, and leaves to the left. With re-check (the default) the arm stops
# before it and goes on after it left; `sct-drake simulate mug_table_crossing --no-recheck` is
# the counterfactual, in which the hand runs into it.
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
  start_pose: {xyz: [0.62, -0.45, 0.90], rpy_deg: [90, 0, 90]}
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
obstacles:
  - id: forearm
    model: package://sct_drake_models/objects/forearm.sdf
    pose: {xyz: [0.85, -0.90, 0.80], rpy_deg: [0, 0, 90]}
    waypoints:
      - {t: 11.0, xyz: [0.85, 0.20, 0.80], rpy_deg: [0, 0, 90]}
