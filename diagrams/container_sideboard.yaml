# Fig. 5 of the paper: the hand is close to the bottle, but the shelf's sideboard stands between them.
# The shelf opens to the left (toward the wheelchair's centre line); the bottle stands 5 cm behind its
# open side and 20 cm from the sideboard, so that from in front of the open side, around the
# sideboard's front edge, the hand can grasp it: refused from here, feasible from nearby (the
# fallback's suggestion, issue 16). The hand starts 29 cm from the bottle, pointing at it, its
# fingers 3 cm from the sideboard, every joint at least 6% of its range from its limits.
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
  start_configuration: [-1.8888, 1.5063, 0.5875, 0.7269, 1.8431, 0.4577, -0.9385, 0.8827]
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
    pose: {xyz: [1.07, -0.45, 0.0], rpy_deg: [0, 0, -90]}
    fixed: true
  - id: container
    object_class: container
    model: package://sct_drake_models/objects/container.sdf
    pose: {xyz: [0.97, -0.50, 0.75], rpy_deg: [0, 0, 0]}
