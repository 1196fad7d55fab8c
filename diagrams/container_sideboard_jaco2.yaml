# Fig. 5 of the paper: the hand is close to the bottle, but the shelf's sideboard stands between them.
# JACO2 (j2s7s300) copy of container_sideboard.yaml with the scene and the hand's start moved 0.10 m toward the
# wheelchair: the JACO2 reaches less far forward than the EDAN-like arm (mug_table_jaco2.yaml moves its scene
# 0.2 m), but this near the wheelchair its elbow (joint 4) comes to its limit: at the start here, the hand 0.585 m
# forward of the wheelchair's origin, it is 0.27 rad from it; the bottle, 0.87 m forward, is within reach from
# the shelf's open side.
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
  start_configuration: [-2.0729, 3.9128, 1.6053, 5.4891, -3.5746, 1.8632, -2.1448]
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
  - id: shelf
    object_class: shelf
    model: package://sct_drake_models/objects/shelf.sdf
    pose: {xyz: [0.97, -0.45, 0.0], rpy_deg: [0, 0, -90]}
    fixed: true
  - id: container
    object_class: container
    model: package://sct_drake_models/objects/container.sdf
    pose: {xyz: [0.87, -0.50, 0.75], rpy_deg: [0, 0, 0]}
