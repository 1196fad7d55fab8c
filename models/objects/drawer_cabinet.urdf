<?xml version="1.0"?>
<!-- A cabinet with one drawer. Origin on the floor at the centre of the front face; the cabinet
     extends along +x (away from a robot in front of it), the drawer slides out along -x on the
     prismatic joint `drawer_slide` (0 closed, 0.25 m fully open). The long horizontal handle runs
     along y; `handle_frame` is at its centre: x into the cabinet, z up. -->
<robot name="drawer_cabinet" xmlns:drake="http://drake.mit.edu">
  <link name="cabinet">
    <inertial>
      <mass value="20"/>
      <inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="top_visual">
      <origin xyz="0.2 0 0.73" rpy="0 0 0"/>
      <geometry><box size="0.40 0.50 0.04"/></geometry>
      <material name="top_visual_material"><color rgba="0.75 0.6 0.42 1"/></material>
    </visual>
    <visual name="left_visual">
      <origin xyz="0.2 0.24 0.355" rpy="0 0 0"/>
      <geometry><box size="0.40 0.02 0.71"/></geometry>
      <material name="left_visual_material"><color rgba="0.75 0.6 0.42 1"/></material>
    </visual>
    <visual name="right_visual">
      <origin xyz="0.2 -0.24 0.355" rpy="0 0 0"/>
      <geometry><box size="0.40 0.02 0.71"/></geometry>
      <material name="right_visual_material"><color rgba="0.75 0.6 0.42 1"/></material>
    </visual>
    <visual name="back_visual">
      <origin xyz="0.39 0 0.355" rpy="0 0 0"/>
      <geometry><box size="0.02 0.46 0.71"/></geometry>
      <material name="back_visual_material"><color rgba="0.75 0.6 0.42 1"/></material>
    </visual>
    <visual name="lower_front_visual">
      <origin xyz="0.01 0 0.25" rpy="0 0 0"/>
      <geometry><box size="0.02 0.46 0.50"/></geometry>
      <material name="lower_front_visual_material"><color rgba="0.7 0.55 0.38 1"/></material>
    </visual>
    <visual name="runner_visual">
      <origin xyz="0.2 0 0.51" rpy="0 0 0"/>
      <geometry><box size="0.38 0.46 0.02"/></geometry>
      <material name="runner_visual_material"><color rgba="0.6 0.5 0.35 1"/></material>
    </visual>
    <collision name="top_collision">
      <origin xyz="0.2 0 0.73" rpy="0 0 0"/>
      <geometry><box size="0.40 0.50 0.04"/></geometry>
    </collision>
    <collision name="left_collision">
      <origin xyz="0.2 0.24 0.355" rpy="0 0 0"/>
      <geometry><box size="0.40 0.02 0.71"/></geometry>
    </collision>
    <collision name="right_collision">
      <origin xyz="0.2 -0.24 0.355" rpy="0 0 0"/>
      <geometry><box size="0.40 0.02 0.71"/></geometry>
    </collision>
    <collision name="back_collision">
      <origin xyz="0.39 0 0.355" rpy="0 0 0"/>
      <geometry><box size="0.02 0.46 0.71"/></geometry>
    </collision>
    <collision name="lower_front_collision">
      <origin xyz="0.01 0 0.25" rpy="0 0 0"/>
      <geometry><box size="0.02 0.46 0.50"/></geometry>
    </collision>
    <collision name="runner_collision">
      <origin xyz="0.2 0 0.51" rpy="0 0 0"/>
      <geometry><box size="0.38 0.46 0.02"/></geometry>
    </collision>
  </link>
  <link name="drawer">
    <inertial>
      <origin xyz="0.18 0 0.6" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.03" iyy="0.03" izz="0.04" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="front_visual">
      <origin xyz="0 0 0.615" rpy="0 0 0"/>
      <geometry><box size="0.02 0.44 0.17"/></geometry>
      <material name="front_visual_material"><color rgba="0.82 0.7 0.5 1"/></material>
    </visual>
    <visual name="bottom_visual">
      <origin xyz="0.18 0 0.535" rpy="0 0 0"/>
      <geometry><box size="0.34 0.42 0.01"/></geometry>
      <material name="bottom_visual_material"><color rgba="0.82 0.7 0.5 1"/></material>
    </visual>
    <visual name="handle_visual">
      <origin xyz="-0.045 0 0.64" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.01" length="0.30"/></geometry>
      <material name="handle_visual_material"><color rgba="0.6 0.6 0.62 1"/></material>
    </visual>
    <visual name="left_post_visual">
      <origin xyz="-0.025 0.14 0.64" rpy="0 0 0"/>
      <geometry><box size="0.03 0.012 0.012"/></geometry>
      <material name="left_post_visual_material"><color rgba="0.6 0.6 0.62 1"/></material>
    </visual>
    <visual name="right_post_visual">
      <origin xyz="-0.025 -0.14 0.64" rpy="0 0 0"/>
      <geometry><box size="0.03 0.012 0.012"/></geometry>
      <material name="right_post_visual_material"><color rgba="0.6 0.6 0.62 1"/></material>
    </visual>
    <collision name="front_collision">
      <origin xyz="0 0 0.615" rpy="0 0 0"/>
      <geometry><box size="0.02 0.44 0.17"/></geometry>
    </collision>
    <collision name="handle_collision">
      <origin xyz="-0.045 0 0.64" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.01" length="0.30"/></geometry>
      <drake:proximity_properties><drake:mu_dynamic value="1.0"/><drake:mu_static value="1.0"/></drake:proximity_properties>
    </collision>
    <collision name="left_post_collision">
      <origin xyz="-0.025 0.14 0.64" rpy="0 0 0"/>
      <geometry><box size="0.03 0.012 0.012"/></geometry>
    </collision>
    <collision name="right_post_collision">
      <origin xyz="-0.025 -0.14 0.64" rpy="0 0 0"/>
      <geometry><box size="0.03 0.012 0.012"/></geometry>
    </collision>
  </link>
  <joint name="drawer_slide" type="prismatic">
    <parent link="cabinet"/>
    <child link="drawer"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.25" effort="0" velocity="0"/>
    <dynamics damping="5.0"/>
  </joint>
  <frame name="handle_frame" link="drawer" xyz="-0.045 0 0.64" rpy="0 0 0"/>
</robot>
