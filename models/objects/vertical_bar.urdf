<?xml version="1.0"?>
<!-- The dummy target of the Drawer-V sweep (paper sec. VI-A): a vertical bar with no mass and
     no collision geometry, only a visual. `handle_frame` is at its centre: x pointing away from
     a robot that pulls it along -x, z up. Weld it where the trial places it. -->
<robot name="vertical_bar" xmlns:drake="http://drake.mit.edu">
  <link name="bar">
    <inertial>
      <mass value="0"/>
      <inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="bar_visual">
      <geometry><cylinder radius="0.01" length="0.30"/></geometry>
      <material name="bar_visual_material"><color rgba="0.2 0.75 0.3 1"/></material>
    </visual>
  </link>
  <frame name="handle_frame" link="bar" xyz="0 0 0" rpy="0 0 0"/>
</robot>
