<?xml version="1.0"?>
<!-- A parallel gripper on a vertical lift: prismatic fingers, 0 (open, 0.10 m between the pads) to 0.045 m each. -->
<robot name="acme_gripper">
  <link name="acme_base"/>
  <link name="acme_palm">
    <inertial><origin xyz="0 0 0.01"/><mass value="0.5"/><inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial>
    <visual><origin xyz="0 0 0.01"/><geometry><box size="0.13 0.04 0.02"/></geometry></visual>
    <collision><origin xyz="0 0 0.01"/><geometry><box size="0.13 0.04 0.02"/></geometry></collision>
  </link>
  <joint name="acme_lift" type="prismatic">
    <parent link="acme_base"/><child link="acme_palm"/><axis xyz="0 0 1"/>
    <limit lower="-0.2" upper="0.3" effort="100" velocity="0.5"/>
  </joint>
  <link name="acme_finger_left">
    <inertial><mass value="0.05"/><inertia ixx="1.6e-5" ixy="0" ixz="0" iyy="1.6e-5" iyz="0" izz="2e-6"/></inertial>
    <visual><origin xyz="0 0 -0.04"/><geometry><box size="0.01 0.03 0.06"/></geometry></visual>
    <collision><origin xyz="0 0 -0.04"/><geometry><box size="0.01 0.03 0.06"/></geometry></collision>
  </link>
  <joint name="acme_finger_left_joint" type="prismatic">
    <parent link="acme_palm"/><child link="acme_finger_left"/><origin xyz="-0.055 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.045" effort="20" velocity="0.2"/>
  </joint>
  <link name="acme_finger_right">
    <inertial><mass value="0.05"/><inertia ixx="1.6e-5" ixy="0" ixz="0" iyy="1.6e-5" iyz="0" izz="2e-6"/></inertial>
    <visual><origin xyz="0 0 -0.04"/><geometry><box size="0.01 0.03 0.06"/></geometry></visual>
    <collision><origin xyz="0 0 -0.04"/><geometry><box size="0.01 0.03 0.06"/></geometry></collision>
  </link>
  <joint name="acme_finger_right_joint" type="prismatic">
    <parent link="acme_palm"/><child link="acme_finger_right"/><origin xyz="0.055 0 0"/><axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.045" effort="20" velocity="0.2"/>
  </joint>
  <link name="acme_tcp_link"/>
  <joint name="acme_tcp_joint" type="fixed">
    <parent link="acme_palm"/><child link="acme_tcp_link"/><origin xyz="0 0 -0.04" rpy="3.141592653589793 0 0"/>
  </joint>
</robot>
