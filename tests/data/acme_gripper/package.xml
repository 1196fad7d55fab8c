<?xml version="1.0"?>
<!-- A small vendor-style package for the tests: a parallel gripper with prismatic fingers on a
     one-joint lift (acme_gripper.urdf), the same gripper with the second finger a <mimic> of the
     first (acme_gripper_mimic.urdf); tests/test_hands.py writes the objects. No transmissions: the scenario's
     loader adds the actuators from <limit effort> (N for the prismatic joints). -->
<package format="2">
  <name>acme_gripper</name>
  <version>1.0.0</version>
  <description>Test gripper for sct-drake</description>
  <maintainer email="tests@example.org">tests</maintainer>
  <license>BSD-3-Clause</license>
</package>
