# The Drawer-V task (paper sec. VI-A): grasp a vertical bar anywhere along its 0.3 m (the region's
# maximum length) and pull it. TSR origin w: the bar's handle_frame (x away from the robot, z
# along the bar). The EE approaches along its z axis (= x of w'), fingers closing horizontally.
name: drawer_v
description: grasp a vertical bar and pull it
object_frame: handle_frame
bounds:
  x: [0.0, 0.0]
  y: [0.0, 0.0]
  z: [-0.15, 0.15]
  roll: [0.0, 0.0]
  pitch: [0.0, 0.0]
  yaw: [0.0, 0.0]
via_points:
  - {name: entry, xyz: [-0.15, 0.0, 0.0], rpy_deg: [90, 0, 90]}
  - {name: pre_grasp, xyz: [0.0, 0.0, 0.07], rpy_deg: [0, 0, 0]}
  - {name: grasp, xyz: [0.0, 0.0, 0.08], rpy_deg: [0, 0, 0], expected_contact: true}
  - {name: post_grasp, xyz: [0.0, 0.0, -0.15], rpy_deg: [0, 0, 0], expected_contact: true}
states:
  - {name: approach, constraint: guidance, to_via: entry, hand: open, until: near}
  - {name: pre_grasp, constraint: region, from_via: entry, to_via: pre_grasp, hand: open, until: near}
  - {name: grasp, constraint: region, from_via: pre_grasp, to_via: grasp, hand: open, until: near}
  - {name: close_hand, constraint: region, from_via: grasp, to_via: grasp, hand: closed, until: hand_closed}
  - {name: pull, constraint: region, from_via: grasp, to_via: post_grasp, hand: closed, until: near}
transition_tolerance: {position_m: 0.02, rotation_rad: 0.15}
activation_distance_m: 0.25
# Task success in simulation: the EE reached the pulled post-grasp frame within the tolerances.
success: {kind: reach}
