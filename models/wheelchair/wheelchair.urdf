<?xml version="1.0"?>
<!-- A powered wheelchair, origin on the floor under the seat centre; x forward, y left, z up.
     The arm mount post stands on its right side (y < 0); the arm's base frame is the frame
     `arm_mount` at the top of the post. -->
<robot name="wheelchair" xmlns:drake="http://drake.mit.edu">
  <link name="wheelchair_base">
    <inertial>
      <mass value="60"/>
      <inertia ixx="5" iyy="5" izz="5" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="seat_visual">
      <origin xyz="0.05 0 0.47" rpy="0 0 0"/>
      <geometry><box size="0.46 0.46 0.08"/></geometry>
      <material name="seat_visual_material"><color rgba="0.15 0.15 0.18 1"/></material>
    </visual>
    <visual name="back_visual">
      <origin xyz="-0.21 0 0.8" rpy="0 -0.12 0"/>
      <geometry><box size="0.06 0.46 0.60"/></geometry>
      <material name="back_visual_material"><color rgba="0.15 0.15 0.18 1"/></material>
    </visual>
    <visual name="frame_visual">
      <origin xyz="0 0 0.3" rpy="0 0 0"/>
      <geometry><box size="0.60 0.50 0.20"/></geometry>
      <material name="frame_visual_material"><color rgba="0.3 0.3 0.32 1"/></material>
    </visual>
    <visual name="footrest_visual">
      <origin xyz="0.42 0 0.1" rpy="0 0 0"/>
      <geometry><box size="0.25 0.40 0.03"/></geometry>
      <material name="footrest_visual_material"><color rgba="0.3 0.3 0.32 1"/></material>
    </visual>
    <visual name="left_wheel_visual">
      <origin xyz="-0.1 0.3 0.3" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.30" length="0.05"/></geometry>
      <material name="left_wheel_visual_material"><color rgba="0.05 0.05 0.05 1"/></material>
    </visual>
    <visual name="right_wheel_visual">
      <origin xyz="-0.1 -0.3 0.3" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.30" length="0.05"/></geometry>
      <material name="right_wheel_visual_material"><color rgba="0.05 0.05 0.05 1"/></material>
    </visual>
    <visual name="left_caster_visual">
      <origin xyz="0.3 0.2 0.07" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.07" length="0.04"/></geometry>
      <material name="left_caster_visual_material"><color rgba="0.05 0.05 0.05 1"/></material>
    </visual>
    <visual name="right_caster_visual">
      <origin xyz="0.3 -0.2 0.07" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.07" length="0.04"/></geometry>
      <material name="right_caster_visual_material"><color rgba="0.05 0.05 0.05 1"/></material>
    </visual>
    <visual name="mount_post_visual">
      <origin xyz="0.05 -0.4 0.25" rpy="0 0 0"/>
      <geometry><box size="0.08 0.08 0.42"/></geometry>
      <material name="mount_post_visual_material"><color rgba="0.4 0.4 0.45 1"/></material>
    </visual>
    <collision name="seat_collision">
      <origin xyz="0.05 0 0.47" rpy="0 0 0"/>
      <geometry><box size="0.46 0.46 0.08"/></geometry>
    </collision>
    <collision name="back_collision">
      <origin xyz="-0.21 0 0.8" rpy="0 -0.12 0"/>
      <geometry><box size="0.06 0.46 0.60"/></geometry>
    </collision>
    <collision name="frame_collision">
      <origin xyz="0 0 0.3" rpy="0 0 0"/>
      <geometry><box size="0.60 0.50 0.20"/></geometry>
    </collision>
    <collision name="footrest_collision">
      <origin xyz="0.42 0 0.1" rpy="0 0 0"/>
      <geometry><box size="0.25 0.40 0.03"/></geometry>
    </collision>
    <collision name="left_wheel_collision">
      <origin xyz="-0.1 0.3 0.3" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.30" length="0.05"/></geometry>
    </collision>
    <collision name="right_wheel_collision">
      <origin xyz="-0.1 -0.3 0.3" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.30" length="0.05"/></geometry>
    </collision>
    <collision name="mount_post_collision">
      <origin xyz="0.05 -0.4 0.25" rpy="0 0 0"/>
      <geometry><box size="0.08 0.08 0.42"/></geometry>
    </collision>
  </link>
  <frame name="arm_mount" link="wheelchair_base" xyz="0.05 -0.4 0.52" rpy="0 0 0"/>
</robot>
