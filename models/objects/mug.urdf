<?xml version="1.0"?>
<!-- A mug, 0.08 m across and 0.10 m tall, its handle on the +x side. `task_frame` is at the
     centre of the bottom, z up: the TSR origin w of the Mug task. -->
<robot name="mug" xmlns:drake="http://drake.mit.edu">
  <link name="mug">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="3.1e-4" iyy="3.1e-4" izz="2.0e-4" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="body_visual">
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.10"/></geometry>
      <material name="body_visual_material"><color rgba="0.85 0.15 0.12 1"/></material>
    </visual>
    <visual name="handle_visual">
      <origin xyz="0.055 0 0.055" rpy="0 0 0"/>
      <geometry><box size="0.03 0.012 0.06"/></geometry>
      <material name="handle_visual_material"><color rgba="0.85 0.15 0.12 1"/></material>
    </visual>
    <collision name="body_collision">
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.10"/></geometry>
      <drake:proximity_properties><drake:mu_dynamic value="1.0"/><drake:mu_static value="1.0"/></drake:proximity_properties>
    </collision>
    <collision name="handle_collision">
      <origin xyz="0.055 0 0.055" rpy="0 0 0"/>
      <geometry><box size="0.03 0.012 0.06"/></geometry>
    </collision>
  </link>
  <frame name="task_frame" link="mug" xyz="0 0 0" rpy="0 0 0"/>
</robot>
