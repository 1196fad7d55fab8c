<?xml version="1.0"?>
<!-- A table, origin on the floor under the centre of its top; top surface at z = 0.72 m. -->
<robot name="table" xmlns:drake="http://drake.mit.edu">
  <link name="table">
    <inertial>
      <mass value="15"/>
      <inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="top_visual">
      <origin xyz="0 0 0.7" rpy="0 0 0"/>
      <geometry><box size="0.60 0.80 0.04"/></geometry>
      <material name="top_visual_material"><color rgba="0.55 0.38 0.22 1"/></material>
    </visual>
    <visual name="leg_1_visual">
      <origin xyz="0.26 0.36 0.34" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.68"/></geometry>
      <material name="leg_1_visual_material"><color rgba="0.45 0.3 0.18 1"/></material>
    </visual>
    <visual name="leg_2_visual">
      <origin xyz="0.26 -0.36 0.34" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.68"/></geometry>
      <material name="leg_2_visual_material"><color rgba="0.45 0.3 0.18 1"/></material>
    </visual>
    <visual name="leg_3_visual">
      <origin xyz="-0.26 0.36 0.34" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.68"/></geometry>
      <material name="leg_3_visual_material"><color rgba="0.45 0.3 0.18 1"/></material>
    </visual>
    <visual name="leg_4_visual">
      <origin xyz="-0.26 -0.36 0.34" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.68"/></geometry>
      <material name="leg_4_visual_material"><color rgba="0.45 0.3 0.18 1"/></material>
    </visual>
    <collision name="top_collision">
      <origin xyz="0 0 0.7" rpy="0 0 0"/>
      <geometry><box size="0.60 0.80 0.04"/></geometry>
      <drake:proximity_properties><drake:mu_dynamic value="0.8"/><drake:mu_static value="0.8"/></drake:proximity_properties>
    </collision>
    <collision name="leg_1_collision">
      <origin xyz="0.26 0.36 0.34" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.68"/></geometry>
    </collision>
    <collision name="leg_2_collision">
      <origin xyz="0.26 -0.36 0.34" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.68"/></geometry>
    </collision>
    <collision name="leg_3_collision">
      <origin xyz="-0.26 0.36 0.34" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.68"/></geometry>
    </collision>
    <collision name="leg_4_collision">
      <origin xyz="-0.26 -0.36 0.34" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.68"/></geometry>
    </collision>
  </link>
</robot>
