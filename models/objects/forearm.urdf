<?xml version="1.0"?>
<!-- A person's forearm reaching across (a moving obstacle, sct_drake.obstacles): a capsule
     0.05 m across and 0.30 m long along its x axis, the hand a box at the +x end. Its model
     frame is the capsule's centre. 1.5 kg. -->
<robot name="forearm" xmlns:drake="http://drake.mit.edu">
  <link name="forearm">
    <inertial>
      <origin xyz="0.03 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="6.0e-4" iyy="1.4e-2" izz="1.4e-2" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="arm_visual">
      <origin xyz="0 0 0" rpy="0 1.5707963 0"/>
      <geometry><drake:capsule radius="0.025" length="0.25"/></geometry>
      <material name="arm_visual_material"><color rgba="0.93 0.76 0.62 1"/></material>
    </visual>
    <visual name="hand_visual">
      <origin xyz="0.18 0 0" rpy="0 0 0"/>
      <geometry><box size="0.08 0.02 0.07"/></geometry>
      <material name="hand_visual_material"><color rgba="0.93 0.76 0.62 1"/></material>
    </visual>
    <collision name="arm_collision">
      <origin xyz="0 0 0" rpy="0 1.5707963 0"/>
      <geometry><drake:capsule radius="0.025" length="0.25"/></geometry>
    </collision>
    <collision name="hand_collision">
      <origin xyz="0.18 0 0" rpy="0 0 0"/>
      <geometry><box size="0.08 0.02 0.07"/></geometry>
    </collision>
  </link>
</robot>
