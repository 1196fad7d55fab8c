<?xml version="1.0"?>
<!-- A pad that pushes things (a moving obstacle, sct_drake.obstacles): a box 0.03 m thick along
     its y axis, 0.08 m wide and 0.04 m tall (it pushes low: a bottle slides, it does not tip), its model frame at the box's centre. 1 kg. -->
<robot name="pusher" xmlns:drake="http://drake.mit.edu">
  <link name="pusher">
    <inertial>
      <mass value="1.0"/>
      <inertia ixx="2.1e-4" iyy="6.7e-4" izz="6.1e-4" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="visual">
      <geometry><box size="0.08 0.03 0.04"/></geometry>
      <material name="visual_material"><color rgba="0.35 0.45 0.85 1"/></material>
    </visual>
    <collision name="collision">
      <geometry><box size="0.08 0.03 0.04"/></geometry>
      <drake:proximity_properties><drake:mu_dynamic value="0.5"/><drake:mu_static value="0.5"/></drake:proximity_properties>
    </collision>
  </link>
</robot>
