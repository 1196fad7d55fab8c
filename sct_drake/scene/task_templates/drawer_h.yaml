# The Drawer-H task (paper sec. VI, Fig. 7): grasp a drawer's long horizontal handle anywhere
# along it (eq. 6: only y is free), pull the drawer open, let go and back off. TSR origin w: the
# handle_frame (x into the cabinet, z up). The EE approaches along its z axis (= x of w'), the
# fingers close vertically around the bar (EE x = z of w').
name: drawer_h
description: grasp a horizontal drawer handle, pull the drawer open and let go
object_frame: handle_frame
bounds:
  x: [0.0, 0.0]
  y: [-0.12, 0.12]
  z: [0.0, 0.0]
  roll: [0.0, 0.0]
  pitch: [0.0, 0.0]
  yaw: [0.0, 0.0]
via_points:
  - {name: entry, xyz: [-0.15, 0.0, 0.0], rpy_deg: [90, -90, 90]}
  - {name: pre_grasp, xyz: [0.0, 0.0, 0.07], rpy_deg: [0, 0, 0]}
  - {name: grasp, xyz: [0.0, 0.0, 0.08], rpy_deg: [0, 0, 0], expected_contact: true}
  - {name: open, xyz: [0.0, 0.0, -0.20], rpy_deg: [0, 0, 0], expected_contact: true}
  - {name: post_release, xyz: [0.0, 0.0, -0.10], rpy_deg: [0, 0, 0]}
states:
  - {name: approach, constraint: guidance, to_via: entry, hand: open, until: near}
  - {name: pre_grasp, constraint: region, from_via: entry, to_via: pre_grasp, hand: open, until: near}
  - {name: grasp, constraint: region, from_via: pre_grasp, to_via: grasp, hand: open, until: near}
  - {name: close_hand, constraint: region, from_via: grasp, to_via: grasp, hand: closed, until: hand_closed}
  - {name: pull_open, constraint: region, from_via: grasp, to_via: open, hand: closed, until: near}
  - {name: release, constraint: region, from_via: open, to_via: open, hand: open, until: hand_open}
  - {name: retreat, constraint: region, from_via: open, to_via: post_release, hand: open, until: near}
transition_tolerance: {position_m: 0.02, rotation_rad: 0.15}
activation_distance_m: 0.25
# Task success in simulation: the drawer opened at least distance_m, and the hand let go.
success: {kind: open, distance_m: 0.10}
