"""Writes ``jaco2.urdf``: a Kinova JACO2 7-DOF arm with a spherical wrist and the three-fingered
KG-3 hand (Kinova's product code j2s7s300), for Drake.

Where the numbers come from
---------------------------
[D] Kinova's ROS description of the arm, ``kinova_description`` in github.com/Kinovarobotics/kinova-ros
    (read at commit 924781d3, branch noetic-devel):
    - ``urdf/j2s7s300.xacro``: every joint origin (xyz, rpy) and axis of the chain, the position
      limits of joints 2, 4 and 6, the velocity limits (36 deg/s on joints 1-4, 48 deg/s on
      joints 5-7) and the torque limits (40, 80, 40, 40, 20, 20, 20 Nm), the offset of the
      vendor's ``end_effector`` frame (0.16 m beyond the flange of joint 7);
    - ``urdf/kinova_inertial.xacro``: every link's mass and centre of mass, and the solid
      cylinders (height, radius, axis) from which the vendor computes each inertia, which this
      script computes the same way (the hand's inertia uses 0.727 kg, not its 0.99 kg mass,
      as the vendor's does);
    - ``urdf/kinova_finger_set.xacro`` and ``urdf/kinova_common.xacro``: the three finger joints'
      origins on the hand link, their axes, limits (0 open to 1.51 rad closed), effort (2 Nm)
      and velocity (1 rad/s), the offset of the distal phalanx on the proximal one, and the
      transmissions' 160:1 reduction on the arm joints;
    - ``meshes/*.STL``: the outer shapes. The collision primitives below were fitted to them (each
      primitive's size is the mesh's extent along and across its axis); the meshes themselves are
      not used (Drake reads neither STL nor DAE).
[C] Choices of this model, not published by Kinova:
    - Joints 1, 3, 5 and 7 are ``continuous`` in [D] (the real actuators turn without end stops).
      A planner needs finite bounds: this model gives them the +-2 pi (+-360 deg) that [D] itself
      writes as their ``joint_N_lower_limit``/``joint_N_upper_limit`` properties (unused there
      because the joints are continuous): one full turn either way, wider than any task needs.
    - The KG-3 drives each finger with one motor; its distal phalanx is not driven on its own
      (it adapts passively to the object). [D] models it as a second joint per finger. Here it is
      rigid on the proximal phalanx, straight (the tip joint at 0, as at rest), so each finger is
      one body with one actuated joint: the three joints a KG-3 commands.
    - Reflected rotor inertia (``drake:rotor_inertia``, gear ratio 1 so the value is the inertia
      seen at the joint): not published. With the 160:1 reduction of [D] a rotor of about
      1e-5 kg m^2 reflects 0.26 kg m^2; this model uses 0.3 on the large actuators (joints 1-4),
      0.1 on the small ones (joints 5-7) and 2e-3 on the fingers (the EDAN-like model's finger
      value: it keeps the fingers' stiff PD stable at the simulation time step).
    - Joint damping: 0 in [D]; 0.5 Nm s/rad here on the arm joints (gear friction) and 0.02 on
      the fingers.
    - Conventions: the joint angles are Kinova's (the ROS driver's joint states), so the arm
      points straight up ("candle") at joints 2, 4, 6 = pi and the others 0. The base frame
      ``j2s7s300_link_base`` is the bottom of the base, z up along joint 1.

The sum of the masses in [D] is 5.56 kg (arm 4.51 kg, hand with fingers 1.05 kg). Kinova's JACO2
user guide was not at hand when this model was written: every number above is [D]'s or a choice
[C], none is from the guide.

Frames: ``j2s7s300_end_effector`` is the vendor's end-effector frame of [D]; ``jaco2_tcp`` is the
tool centre point of the task templates (see ``sct_drake/task_templates/mug.yaml``): between the
fingers where the centre of a grasped 0.08 m mug sits, z the approach direction out of the palm,
x the fingers' closing direction (from the two fingers toward the thumb, as on the EDAN-like
hand), y = z x x (along the mug's axis when grasped from the side).

Every link and finger has primitive collision geometry (capsules, cylinders, boxes), fitted to
the meshes of [D]: at most 5 mm of a mesh lies outside its primitives. Bodies joined by a joint are
filtered by Drake; the three fingers, whose primitives overlap by design when they close, are
filtered among themselves by a collision filter group. Every joint has a transmission (an
actuator) with [D]'s effort limit.

Run ``python models/jaco2/generate_jaco2.py`` to rewrite the URDF; ``tests/scene/test_jaco2.py``
checks that the committed file is this script's output.
"""

from __future__ import annotations

import math
from pathlib import Path

PI = math.pi
DEG = PI / 180.0
PREFIX = "j2s7s300"

# The arm chain of [D] j2s7s300.xacro. Per joint: origin xyz and rpy in the parent link, position
# limits (rad; None: continuous in [D], here +-2 pi, see [C]), velocity (rad/s), effort (Nm),
# reflected rotor inertia (kg m^2, [C]).
ARM_JOINTS = [
    ((0.0, 0.0, 0.15675), (0.0, PI, 0.0), None, 36 * DEG, 40.0, 0.3),
    ((0.0, 0.0016, -0.11875), (-PI / 2, 0.0, PI), (47 * DEG, 313 * DEG), 36 * DEG, 80.0, 0.3),
    ((0.0, -0.205, 0.0), (-PI / 2, 0.0, 0.0), None, 36 * DEG, 40.0, 0.3),
    ((0.0, 0.0, -0.205), (PI / 2, 0.0, PI), (30 * DEG, 330 * DEG), 36 * DEG, 40.0, 0.3),
    ((0.0, 0.2073, -0.0114), (-PI / 2, 0.0, PI), None, 48 * DEG, 20.0, 0.1),
    ((0.0, 0.0, -0.10375), (PI / 2, 0.0, PI), (65 * DEG, 295 * DEG), 48 * DEG, 20.0, 0.1),
    ((0.0, 0.10375, 0.0), (-PI / 2, 0.0, PI), None, 48 * DEG, 20.0, 0.1),
]
CONTINUOUS_RANGE = (-2 * PI, 2 * PI)
ARM_DAMPING = 0.5
LINK_NAMES = [f"{PREFIX}_link_base"] + [f"{PREFIX}_link_{i}" for i in range(1, 8)]
ARM_JOINT_NAMES = [f"{PREFIX}_joint_{i}" for i in range(1, 8)]

# [D] kinova_inertial.xacro, per link: mass (kg), centre of mass, and the solid cylinder the
# vendor's inertia is computed from: (mass used, height, radius, axis).
INERTIALS = {
    "link_base": (0.46784, (0.0, 0.0, 0.1255), (0.46784, 0.14, 0.04, "z")),
    "link_1": (0.7477, (0.0, -0.002, -0.0605), (0.7477, 0.14, 0.04, "z")),
    "link_2": (0.8447, (0.0, -0.103563213, 0.0), (0.8447, 0.18, 0.03, "y")),
    "link_3": (0.8447, (0.0, 0.0, -0.1022447445), (0.8447, 0.18, 0.03, "z")),
    "link_4": (0.6763, (0.0, 0.081, -0.0086), (0.6763, 0.15, 0.03, "y")),
    "link_5": (0.463, (0.0, 0.0028848942, -0.0541932613), (0.463, 0.1, 0.02, "z")),
    "link_6": (0.463, (0.0, 0.0497208855, -0.0028562765), (0.463, 0.1, 0.02, "y")),
    "link_7": (0.99, (0.0, 0.0, -0.06), (0.727, 0.03, 0.04, "z")),
}
# Proximal and distal phalanx of [D]: 0.01 kg each, centre 0.022 m along the phalanx, inertia of
# a cylinder 0.03 m long and 0.004 m in radius about the finger frame's z axis.
PHALANX_MASS = 0.01
PHALANX_COM_X = 0.022
PHALANX_CYLINDER = (0.03, 0.004)
DISTAL_OFFSET = (0.044, -0.003, 0.0)  # the tip joint's origin on the proximal phalanx [D]

# Collision and visual primitives fitted to the meshes of [D], in each link's frame.
# ("capsule", (x0, y0, z0), (x1, y1, z1), radius): a capsule around the segment p0-p1;
# ("cylinder", centre, rpy, radius, length); ("box", centre, size).
LINK_SHAPES = {
    # The base: a tube 0.0826 m across from the mounting face to joint 1, and its connector panel.
    "link_base": [("cylinder", (0.0, 0.0, 0.0784), (0.0, 0.0, 0.0), 0.0413, 0.1568), ("box", (0.0, 0.027, 0.0947), (0.0766, 0.016, 0.0585))],
    # The shoulder: the tube on to joint 2, and the boxy half of joint 2's actuator below it.
    "link_1": [
        ("cylinder", (0.0, 0.0, -0.0325), (0.0, 0.0, 0.0), 0.0413, 0.065),
        ("box", (0.0, -0.01985, -0.1), (0.0826, 0.0429, 0.092)),
        ("cylinder", (0.0, -0.01985, -0.11875), (PI / 2, 0.0, 0.0), 0.0413, 0.0429),
    ],
    # The upper arm, first half: joint 2's actuator (off-centre along its axis) and the tube to joint 3.
    "link_2": [("capsule", (0.0, 0.0, -0.02), (0.0, -0.205, 0.0), 0.0413)],
    # The upper arm, second half: the tube from joint 3 down to joint 4's actuator.
    "link_3": [("capsule", (0.0, 0.0, -0.02), (0.0, 0.02, -0.205), 0.0413)],
    # The forearm: joint 4's actuator, then a tube narrowing to the small wrist actuators.
    "link_4": [("capsule", (0.0, 0.0, -0.02), (0.0, 0.04, -0.016), 0.0413), ("capsule", (0.0, 0.06, -0.0114), (0.0, 0.2073, -0.0114), 0.0316)],
    # The spherical wrist: two elbows of the small actuators.
    "link_5": [("capsule", (0.0, 0.0, 0.0), (0.0, 0.016, -0.10375), 0.0316)],
    "link_6": [("capsule", (0.0, 0.0, -0.016), (0.0, 0.10375, 0.0), 0.0316)],
    # The hand: the last actuator, and the palm housing the finger motors.
    "link_7": [("cylinder", (0.0, 0.0, -0.0175), (0.0, 0.0, 0.0), 0.0335, 0.035), ("box", (0.0, 0.00175, -0.0755), (0.093, 0.1055, 0.081))],
}
# A phalanx in its own frame (x along it, y toward the pad side, z along the joint axis):
# proximal x -0.007..0.050, distal x -0.005..0.044 beyond the tip joint [D meshes].
PROXIMAL_BOX = ((0.0215, -0.008, 0.0), (0.057, 0.026, 0.023))
DISTAL_BOX = ((0.0195, -0.0045, 0.0), (0.049, 0.020, 0.0226))

# The KG-3's fingers [D kinova_finger_set.xacro]: name, origin on the hand link (xyz, rpy).
# finger_1 is the thumb, on the hand's +y side; finger_2 and finger_3 face it from the -y side.
FINGERS = [
    ("finger_1", (0.00279, 0.03126, -0.11467), (-1.7047873384941834, 0.6476144647144773, 1.67317415161155)),
    ("finger_2", (0.02226, -0.02707, -0.11482), (-1.570796327, 0.649262481663582, -1.38614049188413)),
    ("finger_3", (-0.02226, -0.02707, -0.11482), (-1.570796327, 0.649262481663582, -1.75545216211587)),
]
FINGER_LIMITS = (0.0, 1.51)  # rad: 0 open, 1.51 closed [D]
FINGER_EFFORT = 2.0  # Nm [D]
FINGER_VELOCITY = 1.0  # rad/s [D]
FINGER_DAMPING = 0.02
FINGER_ROTOR_INERTIA = 2e-3

# The vendor's end-effector frame on link 7 [D].
END_EFFECTOR = ((0.0, 0.0, -0.16), (PI, 0.0, PI / 2))
# The tool centre point on link 7: between the fingers, where the centre of a grasped 0.08 m
# mug sits: its surface then clears the palm by 14 mm and the open fingers by 15 mm, and all
# three fingers first touch it at 0.55-0.57 rad, on the proximal phalanges. Midway between the
# thumb's and the fingers' bases in y. Axes: x = +y of link 7 (toward the thumb), y = +x of
# link 7, z = -z of link 7 (out of the palm): the vendor's end-effector axes.
TCP = ((0.0, 0.002, -0.17), (PI, 0.0, PI / 2))

LINK_COLOR = (0.16, 0.16, 0.18, 1.0)  # the JACO's dark carbon-fibre grey
ACTUATOR_COLOR = (0.07, 0.07, 0.08, 1.0)  # black actuator housings and fingers
RING_COLOR = (0.55, 0.56, 0.6, 1.0)  # the grey rings at the joints (visual only)


def _num(value: float) -> str:
    text = f"{value:.10g}"
    return "0" if text == "-0" else text


def _fmt(values) -> str:
    return " ".join(_num(v) for v in values)


def _cylinder_inertia(mass, height, radius, axis):
    """Solid cylinder about its centre, its axis along ``axis``: as [D]'s ``inertia_cylinder``."""
    across = mass * (3 * radius**2 + height**2) / 12.0
    along = mass * radius**2 / 2.0
    return {"x": (along, across, across), "y": (across, along, across), "z": (across, across, along)}[axis]


def _finger_inertial():
    """Mass, centre of mass and inertia (about it) of a proximal and a straight distal phalanx."""
    com_p = (PHALANX_COM_X, 0.0, 0.0)
    com_d = (DISTAL_OFFSET[0] + PHALANX_COM_X, DISTAL_OFFSET[1], DISTAL_OFFSET[2])
    mass = 2 * PHALANX_MASS
    com = tuple((a + b) / 2 for a, b in zip(com_p, com_d))
    own = _cylinder_inertia(PHALANX_MASS, *PHALANX_CYLINDER, "z")
    inertia = [0.0] * 6  # ixx iyy izz ixy ixz iyz
    for c in (com_p, com_d):
        dx, dy, dz = (c[i] - com[i] for i in range(3))
        inertia[0] += own[0] + PHALANX_MASS * (dy**2 + dz**2)
        inertia[1] += own[1] + PHALANX_MASS * (dx**2 + dz**2)
        inertia[2] += own[2] + PHALANX_MASS * (dx**2 + dy**2)
        inertia[3] -= PHALANX_MASS * dx * dy
        inertia[4] -= PHALANX_MASS * dx * dz
        inertia[5] -= PHALANX_MASS * dy * dz
    return mass, com, inertia


def _inertial(mass, com, inertia):
    ixx, iyy, izz, ixy, ixz, iyz = (tuple(inertia) + (0.0, 0.0, 0.0))[:6]
    return (
        f'    <inertial>\n      <origin xyz="{_fmt(com)}"/>\n      <mass value="{_num(mass)}"/>\n'
        f'      <inertia ixx="{ixx:.6g}" ixy="{ixy:.6g}" ixz="{ixz:.6g}" iyy="{iyy:.6g}" iyz="{iyz:.6g}" izz="{izz:.6g}"/>\n'
        f"    </inertial>\n"
    )


def _capsule_pose(p0, p1):
    """Centre, rpy and length of a capsule around segment p0-p1 (Drake's capsules lie along z)."""
    d = [b - a for a, b in zip(p0, p1)]
    length = math.sqrt(sum(c * c for c in d))
    centre = tuple((a + b) / 2 for a, b in zip(p0, p1))
    ux, uy, uz = (c / length for c in d)
    # z onto u: a rotation about x by roll, then about y by pitch (R = Ry(pitch) Rx(roll)).
    roll = math.atan2(-uy, math.hypot(ux, uz))
    pitch = math.atan2(ux, uz)
    return centre, (roll, pitch, 0.0), length


def _geometry(name, shape, rgba, *, visual=True, collision=True):
    kind = shape[0]
    if kind == "capsule":
        _, p0, p1, radius = shape
        xyz, rpy, length = _capsule_pose(p0, p1)
        geometry = f'<capsule radius="{_num(radius)}" length="{length:.6g}"/>'
    elif kind == "cylinder":
        _, xyz, rpy, radius, length = shape
        geometry = f'<cylinder radius="{_num(radius)}" length="{_num(length)}"/>'
    else:
        _, xyz, size = shape
        rpy = (0.0, 0.0, 0.0)
        geometry = f'<box size="{_fmt(size)}"/>'
    origin = f'<origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>'
    text = ""
    if visual:
        text += (
            f'    <visual name="{name}_visual">\n      {origin}\n      <geometry>{geometry}</geometry>\n'
            f'      <material name="{name}_material"><color rgba="{_fmt(rgba)}"/></material>\n    </visual>\n'
        )
    if collision:
        text += f'    <collision name="{name}_collision">\n      {origin}\n      <geometry>{geometry}</geometry>\n    </collision>\n'
    return text


def _joint(name, parent, child, xyz, rpy, axis, limits, effort, velocity, damping):
    lower, upper = limits
    return (
        f'  <joint name="{name}" type="revolute">\n    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
        f'    <origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>\n    <axis xyz="{_fmt(axis)}"/>\n'
        f'    <limit lower="{_num(lower)}" upper="{_num(upper)}" effort="{_num(effort)}" velocity="{_num(velocity)}"/>\n'
        f'    <dynamics damping="{_num(damping)}"/>\n  </joint>\n'
    )


def _transmission(joint, rotor_inertia):
    return (
        f'  <transmission name="{joint}_transmission">\n'
        f"    <type>transmission_interface/SimpleTransmission</type>\n"
        f'    <joint name="{joint}"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>\n'
        f'    <actuator name="{joint}_actuator">\n'
        f'      <drake:rotor_inertia value="{_num(rotor_inertia)}"/>\n      <drake:gear_ratio value="1"/>\n'
        f"    </actuator>\n  </transmission>\n"
    )


def _ring(name, xyz, rpy, radius):
    """A visual-only grey ring at an actuator joint, as on the real arm."""
    return _geometry(f"{name}_ring", ("cylinder", xyz, rpy, radius + 0.001, 0.012), RING_COLOR, collision=False)


def make_urdf() -> str:
    parts = [
        '<?xml version="1.0"?>\n',
        "<!-- Generated by models/jaco2/generate_jaco2.py; edit that script, not this file. Kinova JACO2\n"
        "     7-DOF spherical wrist with the KG-3 hand (j2s7s300): kinematics, limits, masses and efforts from\n"
        "     Kinova's kinova-ros description (kinova_description/urdf); see the script for every source. -->\n",
        '<robot name="jaco2" xmlns:drake="http://drake.mit.edu">\n',
    ]
    for index, link in enumerate(LINK_NAMES):
        key = link[len(PREFIX) + 1 :]
        mass, com, (m_inertia, height, radius, axis) = INERTIALS[key]
        parts.append(f'  <link name="{link}">\n')
        parts.append(_inertial(mass, com, _cylinder_inertia(m_inertia, height, radius, axis)))
        for number, shape in enumerate(LINK_SHAPES[key]):
            color = ACTUATOR_COLOR if (shape[0] == "box" or number > 0) else LINK_COLOR
            parts.append(_geometry(f"{link}_{number}", shape, color))
        if index < len(ARM_JOINTS):
            # The grey ring where the next joint's actuator meets this link.
            xyz, rpy = ARM_JOINTS[index][:2]
            ring_radius = 0.0413 if index < 4 else 0.0316
            parts.append(_ring(f"{link}", xyz, rpy, ring_radius))
        parts.append("  </link>\n")
        if index > 0:
            xyz, rpy, limits, velocity, effort, rotor = ARM_JOINTS[index - 1]
            joint = ARM_JOINT_NAMES[index - 1]
            parts.append(_joint(joint, LINK_NAMES[index - 1], link, xyz, rpy, (0, 0, 1), limits or CONTINUOUS_RANGE, effort, velocity, ARM_DAMPING))
            parts.append(_transmission(joint, rotor))

    hand = LINK_NAMES[-1]
    finger_mass, finger_com, finger_inertia = _finger_inertial()
    (p_centre, p_size), (d_centre, d_size) = PROXIMAL_BOX, DISTAL_BOX
    distal_centre = tuple(a + b for a, b in zip(DISTAL_OFFSET, d_centre))
    finger_links = []
    for name, xyz, rpy in FINGERS:
        link = f"{PREFIX}_link_{name}"
        joint = f"{PREFIX}_joint_{name}"
        finger_links.append(link)
        parts.append(f'  <link name="{link}">\n')
        parts.append(_inertial(finger_mass, finger_com, finger_inertia))
        parts.append(_geometry(f"{link}_proximal", ("box", p_centre, p_size), ACTUATOR_COLOR))
        parts.append(_geometry(f"{link}_distal", ("box", distal_centre, d_size), ACTUATOR_COLOR))
        parts.append("  </link>\n")
        parts.append(_joint(joint, hand, link, xyz, rpy, (0, 0, 1), FINGER_LIMITS, FINGER_EFFORT, FINGER_VELOCITY, FINGER_DAMPING))
        parts.append(_transmission(joint, FINGER_ROTOR_INERTIA))

    (ee_xyz, ee_rpy), (tcp_xyz, tcp_rpy) = END_EFFECTOR, TCP
    parts.append(f'  <frame name="{PREFIX}_end_effector" link="{hand}" xyz="{_fmt(ee_xyz)}" rpy="{_fmt(ee_rpy)}"/>\n')
    parts.append(f'  <frame name="jaco2_tcp" link="{hand}" xyz="{_fmt(tcp_xyz)}" rpy="{_fmt(tcp_rpy)}"/>\n')
    # The closing fingers interleave (the thumb passes between finger_2 and finger_3): their
    # primitives overlap by design. No other pair of links that are not neighbours in the chain
    # overlaps anywhere in the joint limits (3000 random configurations), so no other is filtered.
    groups = [("jaco2_fingers", finger_links)]
    for group, members in groups:
        parts.append(f'  <drake:collision_filter_group name="{group}">\n')
        for member in members:
            parts.append(f'    <drake:member link="{member}"/>\n')
        parts.append(f'    <drake:ignored_collision_filter_group name="{group}"/>\n  </drake:collision_filter_group>\n')
    parts.append("</robot>\n")
    return "".join(parts)


URDF_PATH = Path(__file__).with_name("jaco2.urdf")

if __name__ == "__main__":
    URDF_PATH.write_text(make_urdf())
    print(f"wrote {URDF_PATH}")
