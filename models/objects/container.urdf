<?xml version="1.0"?>
<!-- A tall cylindrical container (a bottle), 0.07 m across and 0.25 m tall. `task_frame` is at
     the centre of the bottom, z up: the TSR origin w of the Container task. -->
<robot name="container" xmlns:drake="http://drake.mit.edu">
  <link name="container">
    <inertial>
      <origin xyz="0 0 0.125" rpy="0 0 0"/>
      <mass value="0.35"/>
      <inertia ixx="1.93e-3" iyy="1.93e-3" izz="2.1e-4" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="body_visual">
      <origin xyz="0 0 0.125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.25"/></geometry>
      <material name="body_visual_material"><color rgba="0.1 0.45 0.85 1"/></material>
    </visual>
    <collision name="body_collision">
      <origin xyz="0 0 0.125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.25"/></geometry>
      <drake:proximity_properties><drake:mu_dynamic value="1.0"/><drake:mu_static value="1.0"/></drake:proximity_properties>
    </collision>
  </link>
  <frame name="task_frame" link="container" xyz="0 0 0" rpy="0 0 0"/>
</robot>
