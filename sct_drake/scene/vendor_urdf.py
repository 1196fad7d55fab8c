"""What a vendor's URDF carries that Drake's parser refuses, and the scenario's collision filters.

:func:`normalize` edits a parsed URDF (an ``ElementTree`` root) in place and returns what it
changed (empty for every model ``models/`` ships); ``sct_drake.scene.meshes.loadable_model`` writes
the edited copy into its cache, never touching the vendor's file. What it edits and why:
docs/design-notes.md.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from pathlib import Path

from sct_drake.scene.actuators import mimics_of
from sct_drake.scene.scenario import ScenarioError

DRAKE_NAMESPACE = "http://drake.mit.edu"
_GROUP = f"{{{DRAKE_NAMESPACE}}}collision_filter_group"
_MEMBER = f"{{{DRAKE_NAMESPACE}}}member"
_IGNORED = f"{{{DRAKE_NAMESPACE}}}ignored_collision_filter_group"
SIMPLE_TRANSMISSION = "transmission_interface/SimpleTransmission"


def _drop_world(root: ElementTree.Element) -> list[str]:
    worlds = [link for link in root.findall("link") if link.get("name") == "world"]
    if not worlds:
        return []
    for link in worlds:
        root.remove(link)
    dropped = []
    for joint in root.findall("joint"):
        parent = joint.find("parent")
        if parent is not None and parent.get("link") == "world":
            root.remove(joint)
            dropped.append(joint.get("name") or "?")
    return [f"dropped the link 'world' and its joints {dropped} (the scenario mounts the robot)"]


def _transmission_type(transmission: ElementTree.Element) -> str:
    kind = transmission.find("type")
    return (kind.text or "").strip() if kind is not None else (transmission.get("type") or "").strip()


def _drop_duplicate_transmissions(root: ElementTree.Element) -> list[str]:
    seen: set[str] = set()
    dropped = []
    for transmission in root.findall("transmission"):
        if not _transmission_type(transmission).endswith("SimpleTransmission"):
            continue
        joint = transmission.find("joint")
        name = joint.get("name") if joint is not None else None
        if name is None:
            continue
        if name in seen:
            root.remove(transmission)
            dropped.append(transmission.get("name") or name)
        seen.add(name)
    return [f"dropped the transmissions {dropped} (a second one on a joint)"] if dropped else []


def _drop_unusable_transmissions(root: ElementTree.Element) -> list[str]:
    """Transmissions Drake cannot use: another type than ``SimpleTransmission`` (a wrist's
    differential: Drake ignores it with a warning), or one naming a joint the file does not have
    (an arm cut from a whole robot: Drake refuses the file). Their joints get actuators from their
    effort limits, as any joint without a transmission does."""
    joints = {joint.get("name") for joint in root.findall("joint")}
    dropped = []
    for transmission in root.findall("transmission"):
        named = [joint.get("name") for joint in transmission.findall("joint")]
        if not _transmission_type(transmission).endswith("SimpleTransmission") or any(name not in joints for name in named):
            root.remove(transmission)
            dropped.append(transmission.get("name") or "?")
    return [f"dropped the transmissions {dropped} (not a SimpleTransmission, or of a joint the file lacks)"] if dropped else []


def _drop_mechanical_reductions(root: ElementTree.Element) -> list[str]:
    dropped = 0
    for actuator in root.iter("actuator"):
        for reduction in actuator.findall("mechanicalReduction"):
            if (reduction.text or "1").strip() not in ("1", "1.0"):
                actuator.remove(reduction)
                dropped += 1
    return [f"dropped {dropped} <mechanicalReduction> (Drake ignores them)"] if dropped else []


def _material_signature(material: ElementTree.Element) -> tuple:
    colour = material.find("color")
    texture = material.find("texture")
    return (colour.get("rgba", "").split() if colour is not None else None, texture.get("filename") if texture is not None else None)


def _rename_conflicting_materials(root: ElementTree.Element) -> list[str]:
    """A named ``<material>`` defined again with another colour (Drake refuses the file) gets a
    name of its own at each later definition, and the references inside that link follow it."""
    seen: dict[str, tuple] = {m.get("name"): _material_signature(m) for m in root.findall("material") if m.get("name")}
    renamed = 0
    for link in root.iter("link"):
        for visual in link.iter("visual"):
            material = visual.find("material")
            if material is None or not material.get("name") or (material.find("color") is None and material.find("texture") is None):
                continue
            name, signature = material.get("name"), _material_signature(material)
            if name not in seen:
                seen[name] = signature
            elif seen[name] != signature:
                renamed += 1
                unique = f"{name}__{link.get('name')}_{renamed}"
                material.set("name", unique)
                seen[unique] = signature
    return [f"renamed {renamed} <material> definition(s) that reuse a name with another colour"] if renamed else []


def _add_collision_filters(root: ElementTree.Element, pairs: list[list[str]], *, source: str) -> list[str]:
    if not pairs:
        return []
    links = {link.get("name") for link in root.findall("link")}
    for index, pair in enumerate(pairs):
        if len(pair) != 2:
            raise ScenarioError(f"{source}: field 'robot.collision_filters[{index}]' must name two links, got {len(pair)}")
        for name in pair:
            if name not in links:
                raise ScenarioError(f"{source}: field 'robot.collision_filters[{index}]': no link '{name}' in the robot model")
    for index, (first, second) in enumerate(pairs):
        name = f"sct_drake_collision_filter_{index}"
        group = ElementTree.SubElement(root, _GROUP, {"name": name})
        for link in dict.fromkeys((first, second)):
            ElementTree.SubElement(group, _MEMBER, {"link": link})
        ElementTree.SubElement(group, _IGNORED, {"name": name})
    return [f"filtered {len(pairs)} collision pair(s) of robot.collision_filters"]


def _drop_safety_controllers(root: ElementTree.Element) -> list[str]:
    """ROS's ``<safety_controller>`` soft limits: Drake ignores them with a warning per joint on
    every load (the joint's ``<limit>`` stands)."""
    dropped = 0
    for joint in root.iter("joint"):
        for element in joint.findall("safety_controller"):
            joint.remove(element)
            dropped += 1
    return [f"dropped {dropped} <safety_controller> (Drake ignores them; the <limit>s stand)"] if dropped else []


def _drop_mimics_of_fixed_joints(root: ElementTree.Element) -> list[str]:
    """A ``<mimic>`` inside a ``fixed`` joint (a vendor that welded a gripper's followers but kept
    their couplings): Drake refuses the file ("has 0 DOF cannot mimic"); a weld has nothing to couple."""
    dropped = []
    for joint in root.iter("joint"):
        if joint.get("type") == "fixed":
            for element in joint.findall("mimic"):
                joint.remove(element)
                dropped.append(joint.get("name") or "?")
    return [f"dropped the <mimic> of the fixed joints {dropped} (a weld has nothing to couple)"] if dropped else []


def _drop_joint_friction(root: ElementTree.Element) -> list[str]:
    """A joint's ``<dynamics friction>``: Drake's plant has no joint friction and warns once per
    joint on every load (the ``damping`` stands)."""
    dropped = 0
    for joint in root.iter("joint"):
        for dynamics in joint.findall("dynamics"):
            if float(dynamics.get("friction", "0") or 0.0) != 0.0:
                del dynamics.attrib["friction"]
                dropped += 1
    return [f"dropped the friction of {dropped} joint(s) (Drake's plant has none; their damping stands)"] if dropped else []


def _widen_mimic_follower_limits(root: ElementTree.Element) -> list[str]:
    """A ``<mimic>`` follower whose own ``<limit>`` excludes where its leader drives it (the PR2
    gripper's parallel links: multiplier -1 on a leader in [0, 0.548], the follower's limit
    [0, 0.548]): the follower starts outside its limits, which makes every inverse kinematics
    infeasible and fights the coupling in simulation. Its limits are widened to that range."""
    joints = {joint.get("name"): joint for joint in root.findall("joint")}
    widened = []
    try:
        mimics = mimics_of(joints.values())
    except ValueError:
        return []  # a bad number: the parser names it
    for name, (leader_name, multiplier, offset) in mimics.items():
        joint, leader = joints[name], joints.get(leader_name)
        limit = joint.find("limit")
        if leader is None or limit is None or leader.find("limit") is None or joint.get("type") not in ("revolute", "prismatic"):
            continue
        try:
            lo, hi = float(limit.get("lower", "0")), float(limit.get("upper", "0"))
            leader_lo, leader_hi = float(leader.find("limit").get("lower", "0")), float(leader.find("limit").get("upper", "0"))
        except ValueError:
            continue  # the parser names a bad number
        driven = sorted((multiplier * leader_lo + offset, multiplier * leader_hi + offset))
        if driven[0] < lo - 1e-9 or driven[1] > hi + 1e-9:
            limit.set("lower", repr(min(lo, driven[0])))
            limit.set("upper", repr(max(hi, driven[1])))
            widened.append(name)
    return [f"widened the limits of the <mimic> followers {widened} to the range their leaders drive them through"] if widened else []


def _cut_arm(root: ElementTree.Element, cut_at: tuple | None) -> list[str]:
    """One arm out of a whole robot (a humanoid's, a mobile manipulator's). ``cut_at`` = (the link
    the arm is mounted on, the arm's joints: the one that hangs from the link is its first). Where
    that link has a parent, or other parts of the robot move, only the link (its frame and
    inertia: its shapes are the rest of the robot's body) and what lies outboard of the first
    joint are kept; the rest (a base, a torso, a head, the other arm) is dropped with its
    transmissions. An arm's own model (the link is its root and nothing outside the arm moves) is
    left as it is."""
    if cut_at is None:
        return []
    base, arm = cut_at
    joints = {joint.get("name"): joint for joint in root.findall("joint")}
    children = {joint.find("child").get("link") for joint in joints.values() if joint.find("child") is not None}
    links = {link.get("name"): link for link in root.findall("link")}
    hanging = [name for name in arm if name in joints and joints[name].find("parent") is not None and joints[name].find("parent").get("link") == base]
    if base not in links or not hanging:
        return []  # names the scenario's checks report, or an arm not mounted on its base_frame
    first = hanging[0]
    joint = joints[first]
    by_parent: dict[str, list] = {}
    for candidate in joints.values():
        by_parent.setdefault(candidate.find("parent").get("link"), []).append(candidate)
    kept_links, kept_joints, stack = {base}, {first}, [joint.find("child").get("link")]
    while stack:
        link = stack.pop()
        kept_links.add(link)
        for child in by_parent.get(link, []):
            kept_joints.add(child.get("name"))
            stack.append(child.find("child").get("link"))
    moving_elsewhere = [name for name, j in joints.items() if name not in kept_joints and j.get("type") not in ("fixed", None)]
    if base not in children and not moving_elsewhere:
        return []  # an arm's own model: nothing else moves, nothing to cut
    for name, link in links.items():
        if name not in kept_links:
            root.remove(link)
    for name, candidate in joints.items():
        if name not in kept_joints:
            root.remove(candidate)
    for element in [*links[base].findall("visual"), *links[base].findall("collision")]:
        links[base].remove(element)
    for transmission in root.findall("transmission"):
        if any(j.get("name") not in kept_joints for j in transmission.findall("joint")):
            root.remove(transmission)
    for gazebo in root.findall("gazebo"):
        if gazebo.get("reference") and gazebo.get("reference") not in kept_links | kept_joints:
            root.remove(gazebo)
    return [f"cut the arm from '{first}' out of the robot: kept {len(kept_links)} of {len(links)} links, '{base}' without its shapes"]


def arm_base_link(path, joint: str, *, source: str) -> str:
    """The link that the joint ``joint`` of the URDF at ``path`` hangs from: the base of the arm
    that begins with it (``sct-drake setup --arm``)."""
    for element in ElementTree.parse(path).getroot().findall("joint"):
        if element.get("name") == joint and element.find("parent") is not None:
            return element.find("parent").get("link")
    raise ScenarioError(f"{source}: --arm: no joint '{joint}' in the model")


def normalize(
    root: ElementTree.Element, *, collision_filters: list[list[str]] = (), source: str = "<scenario>", cut_at: tuple | None = None
) -> list[str]:
    """Edits the URDF ``root`` in place (docs/design-notes.md); returns what it changed (empty: the
    file is fine as it is). An SDF (or anything but a URDF ``<robot>``) is left alone.
    ``cut_at``: (``robot.base_frame``, ``robot.arm_joints``), see :func:`_cut_arm`."""
    if root.tag != "robot":
        if collision_filters:
            raise ScenarioError(f"{source}: field 'robot.collision_filters' needs a URDF robot model (declare the filters in the SDF itself)")
        return []
    ElementTree.register_namespace("drake", DRAKE_NAMESPACE)
    return (
        _drop_world(root)  # first: a Gazebo world link is no robot to cut the arm from
        + _cut_arm(root, cut_at)
        + _drop_unusable_transmissions(root)
        + _drop_duplicate_transmissions(root)
        + _drop_mechanical_reductions(root)
        + _drop_safety_controllers(root)
        + _drop_mimics_of_fixed_joints(root)
        + _drop_joint_friction(root)
        + _widen_mimic_follower_limits(root)
        + _rename_conflicting_materials(root)
        + _add_collision_filters(root, list(collision_filters), source=source)
    )


def vendor_srdf(model_path) -> Path | None:
    """The SRDF (MoveIt's semantic description) a ROS description package keeps beside a URDF:
    ``../srdf/<the URDF's name>.srdf``, or the only SRDF there; None without one."""
    folder = Path(model_path).resolve().parent.parent / "srdf"
    same = folder / (Path(model_path).stem + ".srdf")
    if same.is_file():
        return same
    found = sorted(folder.glob("*.srdf")) if folder.is_dir() else []
    return found[0] if len(found) == 1 else None


def srdf_disabled_pairs(path, links) -> list[list[str]]:
    """The link pairs an SRDF's ``<disable_collisions>`` names (the self-collision matrix MoveIt's
    Setup Assistant wrote for the vendor's real meshes), both links among ``links``; sorted."""
    try:
        root = ElementTree.parse(path).getroot()
    except (ElementTree.ParseError, OSError) as error:
        raise ScenarioError(f"{path}: not a readable SRDF: {error}") from None
    names = set(links)
    pairs = {
        tuple(sorted((element.get("link1"), element.get("link2"))))
        for element in root.iter("disable_collisions")
        if element.get("link1") in names and element.get("link2") in names and element.get("link1") != element.get("link2")
    }
    return [list(pair) for pair in sorted(pairs)]
