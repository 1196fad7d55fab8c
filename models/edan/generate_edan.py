"""Writes ``edan.urdf``: an EDAN-like 8-DOF arm with a three-fingered hand.

The kinematics and limits follow a DLR LWR-III (base to shoulder 0.31 m, shoulder to elbow
0.40 m, elbow to wrist 0.39 m, wrist to flange 0.078 m; +-170 deg on the rolling joints,
+-120 deg on the pitching ones), with one more revolute joint at the mount (EDAN's eighth DOF)
that swings the arm column around a vertical axis with a 0.12 m lever. The hand is a
three-fingered gripper (a thumb facing two fingers), one revolute closing joint per finger.

Every link and finger has primitive collision geometry (capsules, cylinders, boxes). Masses
and inertias are those of solid primitives of plausible size (about 15 kg for the arm, 1.2 kg
for the hand). Every joint has a transmission (an actuator) with the peak torque of the LWR
class as its effort limit, and a reflected rotor inertia, which keeps the fingers' stiff PD
loops stable at the simulation time step.

Run ``python models/edan/generate_edan.py`` to rewrite the URDF; ``tests/scene/test_models.py``
checks that the committed file is this script's output.
"""

from __future__ import annotations

import math
from pathlib import Path

DEG = math.pi / 180.0

# name, parent, origin xyz in parent, axis, limit (rad), effort (Nm), velocity (rad/s), mass (kg),
# capsule (radius, length along z from the joint), reflected rotor inertia (kg m^2)
ARM_LINKS = [
    # The mount joint: a vertical axis, the column offset by 0.12 m.
    ("edan_link_0", "edan_mount", (0.0, 0.0, 0.0), (0, 0, 1), 170, 176.0, 1.7, 2.0, (0.06, 0.10), 0.6),
    ("edan_link_1", "edan_link_0", (0.12, 0.0, 0.10), (0, 0, 1), 170, 176.0, 1.9, 2.5, (0.06, 0.21), 0.6),
    ("edan_link_2", "edan_link_1", (0.0, 0.0, 0.21), (0, 1, 0), 120, 176.0, 1.9, 2.5, (0.06, 0.20), 0.6),
    ("edan_link_3", "edan_link_2", (0.0, 0.0, 0.20), (0, 0, 1), 170, 110.0, 2.2, 2.0, (0.055, 0.20), 0.3),
    ("edan_link_4", "edan_link_3", (0.0, 0.0, 0.20), (0, 1, 0), 120, 110.0, 2.2, 2.0, (0.055, 0.19), 0.3),
    ("edan_link_5", "edan_link_4", (0.0, 0.0, 0.19), (0, 0, 1), 170, 110.0, 2.3, 1.5, (0.05, 0.20), 0.3),
    ("edan_link_6", "edan_link_5", (0.0, 0.0, 0.20), (0, 1, 0), 120, 40.0, 2.3, 1.0, (0.045, 0.06), 0.1),
    ("edan_link_7", "edan_link_6", (0.0, 0.0, 0.078), (0, 0, 1), 170, 40.0, 2.3, 0.3, (0.04, 0.02), 0.1),
]
ARM_JOINT_NAMES = [f"edan_joint_{i}" for i in range(8)]

PALM_SIZE = (0.10, 0.09, 0.06)  # x (closing direction), y, z (approach)
PALM_MASS = 0.8
FINGER_LENGTH = 0.09
FINGER_SIZE = (0.018, 0.022)  # thickness along the closing direction, width
FINGER_MASS = 0.12
FINGER_LIMITS = (-0.45, 1.3)  # rad; 0 is straight, positive closes toward the grasp axis
FINGER_EFFORT = 8.0
FINGER_VELOCITY = 2.0
FINGER_ROTOR_INERTIA = 2e-3
# name, base position on the palm's top face (x, y), closing direction sign along x
FINGERS = [("thumb", (0.045, 0.0), -1), ("finger_a", (-0.045, 0.028), +1), ("finger_b", (-0.045, -0.028), +1)]
# The tool centre point: on the grasp axis, between the finger pads.
TCP_Z = PALM_SIZE[2] + 0.055


def _cylinder_inertia(mass, radius, length):
    ixx = mass * (3 * radius**2 + length**2) / 12.0
    izz = mass * radius**2 / 2.0
    return ixx, ixx, izz


def _box_inertia(mass, sx, sy, sz):
    return (mass * (sy**2 + sz**2) / 12.0, mass * (sx**2 + sz**2) / 12.0, mass * (sx**2 + sy**2) / 12.0)


def _fmt(values):
    return " ".join(f"{v:.6g}" for v in values)


def _inertial(mass, com, inertia):
    ixx, iyy, izz = inertia
    return (
        f'    <inertial>\n      <origin xyz="{_fmt(com)}"/>\n      <mass value="{mass:.6g}"/>\n'
        f'      <inertia ixx="{ixx:.6g}" ixy="0" ixz="0" iyy="{iyy:.6g}" iyz="0" izz="{izz:.6g}"/>\n'
        f"    </inertial>\n"
    )


def _visual_and_collision(name, origin_xyz, origin_rpy, geometry, rgba):
    origin = f'<origin xyz="{_fmt(origin_xyz)}" rpy="{_fmt(origin_rpy)}"/>'
    return (
        f'    <visual name="{name}_visual">\n      {origin}\n      <geometry>{geometry}</geometry>\n'
        f'      <material name="{name}_material"><color rgba="{_fmt(rgba)}"/></material>\n    </visual>\n'
        f'    <collision name="{name}_collision">\n      {origin}\n      <geometry>{geometry}</geometry>\n'
        f"    </collision>\n"
    )


def _joint(name, kind, parent, child, xyz, axis, lower, upper, effort, velocity, damping):
    return (
        f'  <joint name="{name}" type="{kind}">\n    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
        f'    <origin xyz="{_fmt(xyz)}"/>\n    <axis xyz="{_fmt(axis)}"/>\n'
        f'    <limit lower="{lower:.6g}" upper="{upper:.6g}" effort="{effort:.6g}" velocity="{velocity:.6g}"/>\n'
        f'    <dynamics damping="{damping:.6g}"/>\n  </joint>\n'
    )


def _transmission(joint, rotor_inertia):
    return (
        f'  <transmission name="{joint}_transmission">\n'
        f"    <type>transmission_interface/SimpleTransmission</type>\n"
        f'    <joint name="{joint}"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>\n'
        f'    <actuator name="{joint}_actuator">\n'
        f'      <drake:rotor_inertia value="{rotor_inertia:.6g}"/>\n      <drake:gear_ratio value="1"/>\n'
        f"    </actuator>\n  </transmission>\n"
    )


def make_urdf() -> str:
    arm_color = (0.82, 0.84, 0.86, 1.0)
    joint_color = (0.25, 0.35, 0.55, 1.0)
    hand_color = (0.2, 0.2, 0.22, 1.0)
    parts = [
        '<?xml version="1.0"?>\n',
        "<!-- Generated by models/edan/generate_edan.py; edit that script, not this file. -->\n",
        '<robot name="edan" xmlns:drake="http://drake.mit.edu">\n',
        '  <link name="edan_mount">\n',
        _inertial(1.5, (0, 0, -0.03), _cylinder_inertia(1.5, 0.07, 0.06)),
        _visual_and_collision("edan_mount", (0, 0, -0.03), (0, 0, 0), '<cylinder radius="0.07" length="0.06"/>', joint_color),
        "  </link>\n",
    ]
    for index, (link, parent, xyz, axis, limit_deg, effort, velocity, mass, capsule, rotor) in enumerate(ARM_LINKS):
        radius, length = capsule
        parts.append(f'  <link name="{link}">\n')
        parts.append(_inertial(mass, (0, 0, length / 2), _cylinder_inertia(mass, radius, length)))
        if index == 0:
            # The mount column and the horizontal lever to joint 1.
            parts.append(_visual_and_collision(f"{link}_column", (0, 0, 0.05), (0, 0, 0), '<cylinder radius="0.06" length="0.10"/>', joint_color))
            parts.append(_visual_and_collision(f"{link}_lever", (0.06, 0, 0.07), (0, 0, 0), '<box size="0.22 0.10 0.06"/>', joint_color))
        else:
            # A capsule from the joint to the next joint, as far as it can go without overlapping it.
            shaft = max(length - 2 * radius, 0.005)
            parts.append(
                _visual_and_collision(
                    link,
                    (0, 0, length / 2),
                    (0, 0, 0),
                    f'<capsule radius="{radius:.6g}" length="{shaft:.6g}"/>',
                    arm_color if index % 2 else joint_color,
                )
            )
        parts.append("  </link>\n")
        parts.append(_joint(ARM_JOINT_NAMES[index], "revolute", parent, link, xyz, axis, -limit_deg * DEG, limit_deg * DEG, effort, velocity, 2.0))
        parts.append(_transmission(ARM_JOINT_NAMES[index], rotor))

    # The hand: palm welded to the flange, three fingers on its top face.
    sx, sy, sz = PALM_SIZE
    parts.append('  <link name="edan_palm">\n')
    parts.append(_inertial(PALM_MASS, (0, 0, sz / 2), _box_inertia(PALM_MASS, sx, sy, sz)))
    parts.append(_visual_and_collision("edan_palm", (0, 0, sz / 2), (0, 0, 0), f'<box size="{_fmt(PALM_SIZE)}"/>', hand_color))
    parts.append("  </link>\n")
    parts.append(
        '  <joint name="edan_flange_to_palm" type="fixed">\n    <parent link="edan_link_7"/>\n'
        '    <child link="edan_palm"/>\n    <origin xyz="0 0 0.02"/>\n  </joint>\n'
    )
    thickness, width = FINGER_SIZE
    for name, (bx, by), sign in FINGERS:
        link = f"edan_{name}"
        joint = f"edan_{name}_joint"
        parts.append(f'  <link name="{link}">\n')
        parts.append(_inertial(FINGER_MASS, (0, 0, FINGER_LENGTH / 2), _box_inertia(FINGER_MASS, thickness, width, FINGER_LENGTH)))
        parts.append(
            _visual_and_collision(
                link, (0, 0, FINGER_LENGTH / 2), (0, 0, 0), f'<box size="{thickness:.6g} {width:.6g} {FINGER_LENGTH:.6g}"/>', hand_color
            )
        )
        parts.append("  </link>\n")
        # The axis is chosen so that a positive angle turns the finger tip toward the grasp axis.
        lower, upper = FINGER_LIMITS
        parts.append(_joint(joint, "revolute", "edan_palm", link, (bx, by, sz), (0, sign, 0), lower, upper, FINGER_EFFORT, FINGER_VELOCITY, 0.05))
        parts.append(_transmission(joint, FINGER_ROTOR_INERTIA))
    parts.append('  <frame name="edan_tcp" link="edan_palm" xyz="0 0 %.6g" rpy="0 0 0"/>\n' % TCP_Z)
    # Within the hand and the wrist, the primitives of neighbouring links overlap by design.
    parts.append('  <drake:collision_filter_group name="edan_wrist_and_hand">\n')
    for member in ["edan_link_5", "edan_link_6", "edan_link_7", "edan_palm"] + [f"edan_{n}" for n, _, _ in FINGERS]:
        parts.append(f'    <drake:member link="{member}"/>\n')
    parts.append('    <drake:ignored_collision_filter_group name="edan_wrist_and_hand"/>\n  </drake:collision_filter_group>\n')
    parts.append('  <drake:collision_filter_group name="edan_base">\n')
    for member in ["edan_mount", "edan_link_0", "edan_link_1", "edan_link_2"]:
        parts.append(f'    <drake:member link="{member}"/>\n')
    parts.append('    <drake:ignored_collision_filter_group name="edan_base"/>\n  </drake:collision_filter_group>\n')
    parts.append("</robot>\n")
    return "".join(parts)


URDF_PATH = Path(__file__).with_name("edan.urdf")

if __name__ == "__main__":
    URDF_PATH.write_text(make_urdf())
    print(f"wrote {URDF_PATH}")
