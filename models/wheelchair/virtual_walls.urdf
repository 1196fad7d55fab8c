<?xml version="1.0"?>
<!-- Virtual walls around the user's body, legs and head (in the wheelchair frame). On EDAN they
     are a control-level safety feature, not real objects: collision boxes that the planner
     checks, with a translucent illustration so that a viewer sees where they are. -->
<robot name="virtual_walls" xmlns:drake="http://drake.mit.edu">
  <link name="virtual_walls">
    <inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual name="torso_wall_visual">
      <origin xyz="0.02 0 0.88" rpy="0 0 0"/>
      <geometry><box size="0.50 0.52 0.76"/></geometry>
      <material name="torso_wall_visual_material"><color rgba="1.0 0.55 0.1 0.15"/></material>
    </visual>
    <visual name="head_wall_visual">
      <origin xyz="-0.06 0 1.42" rpy="0 0 0"/>
      <geometry><box size="0.34 0.34 0.32"/></geometry>
      <material name="head_wall_visual_material"><color rgba="1.0 0.55 0.1 0.15"/></material>
    </visual>
    <visual name="legs_wall_visual">
      <origin xyz="0.42 0 0.36" rpy="0 0 0"/>
      <geometry><box size="0.34 0.46 0.56"/></geometry>
      <material name="legs_wall_visual_material"><color rgba="1.0 0.55 0.1 0.15"/></material>
    </visual>
    <collision name="torso_wall">
      <origin xyz="0.02 0 0.88" rpy="0 0 0"/>
      <geometry><box size="0.50 0.52 0.76"/></geometry>
    </collision>
    <collision name="head_wall">
      <origin xyz="-0.06 0 1.42" rpy="0 0 0"/>
      <geometry><box size="0.34 0.34 0.32"/></geometry>
    </collision>
    <collision name="legs_wall">
      <origin xyz="0.42 0 0.36" rpy="0 0 0"/>
      <geometry><box size="0.34 0.46 0.56"/></geometry>
    </collision>
  </link>
</robot>
