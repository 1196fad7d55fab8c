# The Container task on the JACO2 driven as a joint-velocity arm (a Kinova over LCM, !JacoLcm): a bottle on the middle board of a shelf whose open front faces the robot.
# JACO2 (j2s7s300) copy of container_shelf.yaml with the scene moved 0.20 m toward the wheelchair (the JACO2
# reaches about 0.2 m less far forward than the EDAN-like arm; see mug_table_jaco2.yaml).
# The same scene as container_shelf_jaco2.yaml; simulate --through-lcm runs it against the simulated
# Kinova driver (100 Hz), simulate alone on the simulated plant with the impedance controller.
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
  start_configuration: [-0.099, 2.885, 0.166, 5.354, 0.078, 4.039, -0.09]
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
    pose: {xyz: [0.78, -0.40, 0.0], rpy_deg: [0, 0, 0]}
    fixed: true
  - id: container
    object_class: container
    model: package://sct_drake_models/objects/container.sdf
    pose: {xyz: [0.89, -0.40, 0.75], rpy_deg: [0, 0, 0]}
driver: !JacoLcm {}
