# The Mug task (paper sec. VI, Fig. 7): grasp a mug (a short cylindrical container) from the side
# and lift it. TSR origin w: the object's task_frame (bottom centre, z up). The hand may approach
# from any yaw (eq. 5: yaw in [-2 pi, 2 pi]) at a height in [z_min, z_max]; roll and pitch of w'
# are fixed. The end-effector offsets are in the frame of w' (the entry) and then each in the
# frame of the previous via point (eq. 7); the EE approaches along its z axis, its x axis (the
# fingers' closing direction) horizontal, its y axis up.
name: mug
description: grasp a mug and lift it
object_frame: task_frame
bounds:
  x: [0.0, 0.0]
  y: [0.0, 0.0]
  z: [0.035, 0.065]
  roll: [0.0, 0.0]
  pitch: [0.0, 0.0]
  yaw: [-6.283185307179586, 6.283185307179586]
via_points:
  - {name: entry, xyz: [-0.15, 0.0, 0.0], rpy_deg: [90, 0, 90]}
  - {name: pre_grasp, xyz: [0.0, 0.0, 0.07], rpy_deg: [0, 0, 0]}
  - {name: grasp, xyz: [0.0, 0.0, 0.08], rpy_deg: [0, 0, 0], expected_contact: true}
  - {name: post_grasp, xyz: [0.0, 0.10, 0.0], rpy_deg: [0, 0, 0], expected_contact: true}
states:
  - {name: approach, constraint: guidance, to_via: entry, hand: open, until: near}
  - {name: pre_grasp, constraint: region, from_via: entry, to_via: pre_grasp, hand: open, until: near}
  - {name: grasp, constraint: region, from_via: pre_grasp, to_via: grasp, hand: open, until: near}
  - {name: close_hand, constraint: region, from_via: grasp, to_via: grasp, hand: closed, until: hand_closed}
  - {name: lift, constraint: region, from_via: grasp, to_via: post_grasp, hand: closed, until: near}
transition_tolerance: {position_m: 0.02, rotation_rad: 0.15}
activation_distance_m: 0.25
# Task success in simulation: the object lifted at least height_m and held for hold_s.
success: {kind: lift, height_m: 0.05, hold_s: 2.0}
