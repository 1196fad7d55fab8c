# The Container task with the bottle pushed 10 cm along the shelf after the activation (issue 15:
# re-check while active): a pad slides in from the right at 0.1 m/s from 0.3 s, pushes the bottle
# from y = -0.40 to -0.30 m and draws back. With re-check (the default) the SCT pauses while the
# pad is in the way and re-anchors at the bottle's new place once it passes; with
# `sct-drake simulate container_shelf_moved --no-recheck` the hand goes where the bottle was.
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
  start_configuration: [-0.241, 0.242, 0.368, 0.022, 1.909, 0.035, -0.705, 1.536]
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
  - id: shelf
    object_class: shelf
    model: package://sct_drake_models/objects/shelf.sdf
    pose: {xyz: [0.98, -0.40, 0.0], rpy_deg: [0, 0, 0]}
    fixed: true
  - id: container
    object_class: container
    model: package://sct_drake_models/objects/container.sdf
    pose: {xyz: [1.09, -0.40, 0.75], rpy_deg: [0, 0, 0]}
obstacles:
  - id: pusher
    model: package://sct_drake_models/objects/pusher.sdf
    pose: {xyz: [1.09, -0.50, 0.78], rpy_deg: [0, 0, 0]}
    waypoints:
      - {t: 0.3, xyz: [1.09, -0.50, 0.78], rpy_deg: [0, 0, 0]}
      - {t: 1.8, xyz: [1.09, -0.35, 0.78], rpy_deg: [0, 0, 0]}
      - {t: 4.3, xyz: [1.09, -0.60, 0.78], rpy_deg: [0, 0, 0]}
