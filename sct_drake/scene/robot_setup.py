"""A vendor's arm-and-hand model read into a scenario's ``robot:`` block (``sct-drake setup``).

From the model as shipped: the arm chain (base to the wrist, where the hand's moving joints
branch off or a joint is named as a finger's), the hand's joints (``<mimic>`` followers folded into
their leaders), open and closed from the joint limits (open: the limit that puts the fingertips
farther from the grasp centre), squeeze from the effort limits (opposing sides balanced), the tool
centre point (the centre of the fingertips' collision boxes at half-open, z along the approach
from the wrist, x along the fingers' closing motion toward the thumb's side: the task templates'
convention), link pairs
that collide in nearly every sampled configuration (overlapping by design), and diagnostics with
the remedy for what it cannot derive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import PrismaticJoint
from pydrake.systems.framework import DiagramBuilder

from sct_drake.scene.actuators import _effort_limits_in_model, _mimics_in_model, actuator_effort_limit
from sct_drake.scene.arm_cut import ALWAYS_SHARE, COLLISION_SAMPLES, overlapping_pairs, set_joint, shoulder_mount_offset
from sct_drake.scene.paths import ScenarioError, resolve_model_path
from sct_drake.scene.plant import _add_model, make_parser
from sct_drake.scene.settings import PLANNER_CLEARANCE_M
from sct_drake.scene.vendor_urdf import arm_base_link

#: Words in a joint's name that make it a finger's.
FINGER_WORDS = ("finger", "thumb", "gripper", "jaw", "knuckle", "claw", "hand")
#: A finger's squeeze is this share of its effort limit (the weaker side's; the other side balanced).
SQUEEZE_SHARE = 0.5


@dataclass
class RobotDerivation:
    """What :func:`derive_robot` found: ``block`` (the robot block's fields, in order), ``notes``
    (field -> a comment for the YAML), ``diagnostics`` (what needs the user, each with its remedy),
    ``shoulder_in_base``: the first arm joint's place in ``base_frame`` where the arm was cut out of
    a whole robot (mounted there, not at the robot's torso), else None."""

    block: dict
    notes: dict = field(default_factory=dict)
    diagnostics: list[str] = field(default_factory=list)
    shoulder_in_base: list | None = None
    #: The names of the model's links (after a cut: the arm's and its base's).
    links: list[str] = field(default_factory=list)


def _fingerish(joint, plant) -> bool:
    """Whether the joint's own name says it moves a finger (its child link's may name the gripper a
    wrist joint carries: SO-100's ``wrist_roll`` turns the link ``gripper``)."""
    return any(word in joint.name().lower() for word in FINGER_WORDS)


def derive_robot(model: str, *, packages: dict | None = None, source: str = "<setup>", arm: str | None = None) -> RobotDerivation:
    """The robot block of ``model`` (a path or ``package://`` URI; ``packages``: ``{name: dir}``;
    ``arm``: the first joint of the arm to take out of a whole robot, cut at the link it hangs from)."""
    packages = dict(packages or {})
    path = resolve_model_path(model, source=source, field_name="model", packages=packages)
    cut_at = (arm_base_link(path, arm, source=source), (arm,)) if arm else None
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    parser = make_parser(plant)
    for name, directory in packages.items():
        parser.package_map().Add(name, str(directory))
    instance = _add_model(parser, model, source=source, field_name="model", packages=packages, cut_at=cut_at)
    joints = [plant.get_joint(index) for index in plant.GetJointIndices(instance)]
    children = {j.child_body().index() for j in joints}
    bodies = [plant.get_body(index) for index in plant.GetBodyIndices(instance)]
    roots = [body for body in bodies if body.index() not in children]
    if len(roots) != 1:
        raise ScenarioError(f"{model}: expected one root link, found {len(roots)} ({', '.join(b.name() for b in roots)})")
    root = roots[0]
    plant.WeldFrames(plant.world_frame(), root.body_frame())
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)

    by_parent: dict = {}
    for joint in joints:
        by_parent.setdefault(joint.parent_body().index(), []).append(joint)

    def has_shapes(body_index) -> bool:
        return bool(plant.GetCollisionGeometriesForBody(plant.get_body(body_index)))

    def subtree_moving(body_index) -> list:
        found = []
        for joint in by_parent.get(body_index, []):
            found += ([joint] if joint.num_velocities() == 1 else []) + subtree_moving(joint.child_body().index())
        return found

    def nearest_moving(body_index) -> list:
        """The moving joints first met below ``body_index``: two or more are the fingers of a hand (a
        joint named as a gripper's that carries them is the wrist: Alex's ``RightGripperYaw``)."""
        found = []
        for joint in by_parent.get(body_index, []):
            found += [joint] if joint.num_velocities() == 1 else nearest_moving(joint.child_body().index())
        return found

    # The arm: the single chain of moving joints from the root, up to where the hand branches off.
    arm, body = [], root.index()
    while True:
        branches = [j for j in by_parent.get(body, []) if j.num_velocities() == 1 or subtree_moving(j.child_body().index())]
        if len(branches) != 1:
            break
        joint = branches[0]
        if joint.num_velocities() == 1:
            if _fingerish(joint, plant) and len(nearest_moving(joint.child_body().index())) < 2:  # a finger carries no fingers
                break
            arm.append(joint)
        body = joint.child_body().index()
    wrist = plant.get_body(arm[-1].child_body().index()) if arm else root
    hand_all = subtree_moving(wrist.index())
    mimics = _mimics_in_model(path) if path.suffix.lower() == ".urdf" else {}
    hand = [j for j in hand_all if j.name() not in mimics]  # a follower moves with its leader
    others = [j for j in joints if j.num_velocities() > 1 or (j.num_positions() > 1)]
    diagnostics = [f"joint '{j.name()}' has {j.num_velocities()} degrees of freedom: the framework takes 1-DOF joints only" for j in others]
    if not arm:
        diagnostics.append(
            f"no arm joint: no single chain of moving joints leads from {root.name()} to a hand; a whole robot's arm: name its first joint with --arm"
        )
    elif len(arm) < 6:
        diagnostics.append(
            f"the arm has {len(arm)} joints: a 6-D pose cannot be commanded freely; its tasks are refused as 'too_few_joints' "
            "(serving them within a region's free axes is not built)"
        )
    fixed_fingers = [
        j.name() for j in joints if j.num_velocities() == 0 and _fingerish(j, plant) and j.parent_body().index() != plant.world_body().index()
    ]
    if not hand:
        note = f" ({len(fixed_fingers)} finger joint(s) are fixed in the model: a rigid gripper)" if fixed_fingers else ""
        diagnostics.append(f"no moving hand joint{note}: grasping tasks are refused with 'no_hand'; drawer tasks still run")

    inspector = scene_graph.model_inspector()

    def tip_centre(joint, approach: np.ndarray | None = None, inward: np.ndarray | None = None, face: np.ndarray | None = None) -> np.ndarray | None:
        """The world centre of the collision boxes of the most distal bodies below ``joint``; with
        ``approach`` (a world direction), of their distal halves along it (the fingertips' pads).
        ``inward`` (a world direction, for a parallel jaw: its closing motion): of those, only the
        boxes whose faces meet the object (within :data:`PAD_FACE_M` of the innermost face).
        ``face`` (a world direction): the pad's face that way, not its centre (a jaw's surface)."""
        # The most distal bodies with shapes: a bare frame welded beyond a fingertip (the PR2's
        # ``l_finger_tip_frame`` on its right tip) is no fingertip.
        leaves = [
            index
            for index in _below(joint.child_body().index(), by_parent)
            if has_shapes(index) and not any(has_shapes(below) for below in _below(index, by_parent) if below != index)
        ]
        centres, distal, proximal, inner = [], [], [], []
        for index in leaves or [joint.child_body().index()]:
            for geometry in plant.GetCollisionGeometriesForBody(plant.get_body(index)):
                obb = inspector.GetObbInGeometryFrame(geometry)
                X_BG = inspector.GetPoseInFrame(geometry)
                X_WB = plant.EvalBodyPoseInWorld(plant_context, plant.get_body(index))
                if obb is None:
                    centres.append((X_WB @ X_BG).translation())
                    distal.append(0.0 if approach is None else float(centres[-1] @ approach))
                    proximal.append(distal[-1])
                    inner.append(0.0 if inward is None else float(centres[-1] @ inward))
                    continue
                X_WO = X_WB @ X_BG @ obb.pose()
                reach = 0.0 if approach is None else float(np.abs(X_WO.rotation().matrix().T @ approach) @ obb.half_width())
                centres.append(X_WO.translation() + 0.5 * reach * (approach if approach is not None else 0.0))
                if face is not None:
                    centres[-1] = centres[-1] + float(np.abs(X_WO.rotation().matrix().T @ face) @ obb.half_width()) * face
                along = 0.0 if approach is None else float(X_WO.translation() @ approach)
                distal.append(along + reach)
                proximal.append(along - reach)
                inner.append(
                    0.0 if inward is None else float(X_WO.translation() @ inward + np.abs(X_WO.rotation().matrix().T @ inward) @ obb.half_width())
                )
        if not centres:
            return None
        if approach is None:
            return np.mean(centres, axis=0)
        # A fingertip built of several boxes (a screw mount and a sledge at its root, a rubber pad
        # at its tip): its pads are the boxes that reach into the distal half of its length.
        middle = (min(proximal) + max(distal)) / 2
        pads = [k for k, d in enumerate(distal) if d > middle + 1e-9]
        if inward is not None:  # a parallel jaw grasps with the faces that meet the object
            innermost = max(inner[k] for k in pads)
            pads = [k for k in pads if inner[k] >= innermost - PAD_FACE_M]
        return np.mean([centres[k] for k in pads], axis=0)

    # The followers move with their leaders (this plant does not enforce <mimic>): set by hand.
    leader_of = {j.name(): mimics[j.name()] for j in hand_all if j.name() in mimics and mimics[j.name()][0] in {h.name() for h in hand}}
    fingers = hand + [j for j in hand_all if j.name() in leader_of]  # every moving finger, followers last

    def fixed_jaw(approach: np.ndarray | None = None, face: np.ndarray | None = None) -> np.ndarray | None:
        """The pad of the wrist's rigid geometry (the wrist and what is welded to it) that reaches
        farthest from the wrist: the fixed jaw of a one-jaw gripper (``approach``: as :func:`tip_centre`)."""
        rigid, stack = [], [wrist.index()]
        while stack:
            index = stack.pop()
            rigid.append(index)
            stack += [j.child_body().index() for j in by_parent.get(index, []) if j.num_velocities() == 0]
        origin = plant.EvalBodyPoseInWorld(plant_context, wrist).translation()
        best, best_reach = None, -1.0
        for index in rigid if len(rigid) == 1 else [i for i in rigid if i != wrist.index()]:
            body = plant.get_body(index)
            for geometry in plant.GetCollisionGeometriesForBody(body):
                obb = inspector.GetObbInGeometryFrame(geometry)
                if obb is None:
                    continue
                X_WO = plant.EvalBodyPoseInWorld(plant_context, body) @ inspector.GetPoseInFrame(geometry) @ obb.pose()
                direction = approach if approach is not None else X_WO.translation() - origin
                norm = float(np.linalg.norm(direction))
                if norm < 1e-9:
                    continue
                direction = direction / norm
                reach = float(np.abs(X_WO.rotation().matrix().T @ direction) @ obb.half_width())
                pad = X_WO.translation() + 0.5 * reach * direction
                if face is not None:  # the jaw's surface that way (toward the moving jaw)
                    pad = pad + float(np.abs(X_WO.rotation().matrix().T @ face) @ obb.half_width()) * face
                if float(np.linalg.norm(pad - origin)) > best_reach:
                    best, best_reach = pad, float(np.linalg.norm(pad - origin))
        return best

    hand_by_name = {j.name(): j for j in hand}

    def set_followers() -> None:
        """Every follower where its leader's position in the context puts it."""
        for joint in fingers[len(hand) :]:
            leader, multiplier, offset = leader_of[joint.name()]
            set_joint(joint, plant_context, multiplier * hand_by_name[leader].GetOnePosition(plant_context) + offset)

    def set_hand(values) -> None:
        for joint, value in zip(hand, values):
            set_joint(joint, plant_context, value)
        set_followers()

    def leader_index(finger) -> int:
        name = leader_of[finger.name()][0] if finger.name() in leader_of else finger.name()
        return [j.name() for j in hand].index(name)

    lower = np.array([j.position_lower_limits()[0] for j in hand])
    upper = np.array([j.position_upper_limits()[0] for j in hand])
    finite = np.isfinite(lower) & np.isfinite(upper)
    lower, upper = np.where(finite, lower, 0.0), np.where(finite, upper, 0.0)
    block: dict = {"model": model, "base_frame": root.body_frame().name(), "mount_frame": "world", "arm_joints": [j.name() for j in arm]}
    notes = {"arm_joints": f"the chain from {root.name()} to {wrist.name()}"}
    X_W_wrist = plant.EvalBodyPoseInWorld(plant_context, wrist)
    tips_missing = []
    hand_open, hand_closed, squeeze = [], [], []
    X_tcp = RigidTransform()
    if hand:
        set_hand((lower + upper) / 2)
        tips = [tip_centre(j) for j in fingers]
        tips_missing = [j.name() for j, tip in zip(fingers, tips) if tip is None]
        have = [tip for tip in tips if tip is not None]
        # One moving jaw: the other jaw is the wrist's own rigid geometry that reaches farthest out.
        fixed = fixed_jaw() if len(fingers) == 1 else None
        centre = np.mean(have + ([fixed] if fixed is not None else []), axis=0) if have else X_W_wrist.translation()
        # Open: the limit at which the fingertip lies farther from the grasp centre.
        for k, joint in enumerate(hand):
            distances = []
            for value in (lower[k], upper[k]):
                middle = (lower + upper) / 2
                middle[k] = value
                set_hand(middle)
                tip = tip_centre(joint)
                distances.append(np.inf if tip is None else float(np.linalg.norm(tip - centre)))
            opened, closed = (lower[k], upper[k]) if distances[0] >= distances[1] else (upper[k], lower[k])
            hand_open.append(float(opened))
            hand_closed.append(float(closed))
        # The closing axis: the principal direction of the fingertips' closing motions.
        motions, closing = [], {}
        for finger in fingers:
            k = leader_index(finger)
            middle = (lower + upper) / 2
            set_hand(middle)
            a = tip_centre(finger)
            middle[k] = middle[k] + 0.05 * (hand_closed[k] - hand_open[k])
            set_hand(middle)
            b = tip_centre(finger)
            if a is not None and b is not None and np.linalg.norm(b - a) > 1e-9:
                motions.append((b - a) / np.linalg.norm(b - a))
                closing[finger.name()] = motions[-1]
        set_hand((lower + upper) / 2)
        z = centre - X_W_wrist.translation()
        z = z / np.linalg.norm(z) if np.linalg.norm(z) > 1e-6 else X_W_wrist.rotation().col(2)
        if motions:
            M = sum(np.outer(m, m) for m in motions)
            M = M - np.outer(z, z) * (z @ M @ z)
            x = np.linalg.eigh(M)[1][:, -1]
        else:
            x = X_W_wrist.rotation().col(0)
        x = x - (x @ z) * z
        x = x / np.linalg.norm(x)
        # The sign: toward the side with fewer fingers (the thumb), as the shipped hands have it;
        # with as many on each side, toward the first finger.
        sides = [0.0 if tip is None else 1.0 if (tip - centre) @ x >= 0 else -1.0 for tip in tips]  # 0: no shapes (a linkage bar)
        fixed_side = None if fixed is None else (1.0 if (fixed - centre) @ x >= 0 else -1.0)
        every = sides + ([fixed_side] if fixed_side is not None else [])
        plus, minus = every.count(1.0), every.count(-1.0)
        if plus > minus or (plus == minus and sides and sides[0] < 0):
            x, sides = -x, [-side for side in sides]
            fixed_side = None if fixed_side is None else -fixed_side
        # Vendors mount their hands square on the wrist: an axis within SNAP_DEG of one of the
        # wrist link's axes is taken as that axis.
        z = _snapped(z, X_W_wrist.rotation().matrix())
        x = x - (x @ z) * z
        x = _snapped(x / np.linalg.norm(x), X_W_wrist.rotation().matrix(), normal_to=z)
        # The grasp centre: midway between the two sides' fingertip pads (the distal halves of
        # their boxes along the approach; the mean of all tips leans toward the side with more fingers).
        tips = [tip_centre(j, approach=z, inward=closing.get(j.name()) if isinstance(j, PrismaticJoint) else None) for j in fingers]
        if have and plus and minus:
            side_tips = {side: [tip for tip, s in zip(tips, sides) if tip is not None and s == side] for side in (1.0, -1.0)}
            if fixed is not None:
                # One moving jaw against a fixed one: the centre lies midway between the jaws'
                # facing surfaces (their boxes' centres would put it inside the thicker jaw).
                side_tips[fixed_side].append(fixed_jaw(approach=z, face=fixed_side * x))
                side_tips[-fixed_side] = [tip_centre(j, approach=z, face=-fixed_side * x) for j in fingers]
            if side_tips[1.0] and side_tips[-1.0]:
                centre = (np.mean(side_tips[1.0], axis=0) + np.mean(side_tips[-1.0], axis=0)) / 2
        R_W_tcp = RotationMatrix(np.column_stack([x, np.cross(z, x), z]))
        X_tcp = X_W_wrist.inverse() @ RigidTransform(R_W_tcp, centre)
        # Squeeze: a share of the weaker side's effort, the fewer-fingered side pressing as the other.
        declared = _effort_limits_in_model(path)
        actuated = {plant.get_joint_actuator(i).joint().index() for i in plant.GetJointActuatorIndices()}
        efforts = np.array([actuator_effort_limit(plant, j) if j.index() in actuated else declared.get(j.name(), np.nan) for j in hand], dtype=float)
        efforts = np.where(np.isfinite(efforts) & (efforts > 0), efforts, 1.0)
        base = SQUEEZE_SHARE * float(np.min(efforts))
        count = {s: sides.count(s) for s in set(sides) if s != 0.0}
        most = max(count.values(), default=1)
        squeeze = [round(min(float(efforts[k]), base * most / count.get(sides[k], most)), 3) for k in range(len(hand))]  # sides[k]: leader k's
        notes["end_effector_offset"] = "the fingertips' centre at half-open; z: the approach from the wrist; x: the fingers' closing axis"
        notes["hand_open"] = "per finger, the limit at which its tip lies farther from the grasp centre"
        notes["hand_squeeze"] = f"{SQUEEZE_SHARE:g} of the weaker effort limit, the side with fewer fingers pressing as hard as the other"
    if tips_missing:
        bare_fingers = [name for name in tips_missing if name in hand_by_name]
        bare_followers = [name for name in tips_missing if name not in hand_by_name]
        if bare_fingers:
            diagnostics.append(f"fingers without collision geometry: {', '.join(bare_fingers)}: they cannot grasp; add <collision> to their links")
        if bare_followers:
            diagnostics.append(
                f"<mimic> followers without collision geometry: {', '.join(bare_followers)}: a linkage bar needs none; "
                "a finger does (add <collision> to its links)"
            )
    concave = _concave_meshes(plant, inspector, _below(wrist.index(), by_parent)) if hand else []
    if concave:
        diagnostics.append(
            "hand links with concave collision meshes: "
            + ", ".join(f"{name} (its convex hull {ratio:.1f}x its volume)" for name, ratio in concave)
            + ": Drake's point contact uses a mesh's convex hull, which fills the space between the jaws, so an object there "
            "cannot be grasped; give these links convex pieces (a convex decomposition, e.g. CoACD's, one <collision> per piece)"
        )
    bare = [b.name() for b in bodies if not plant.GetCollisionGeometriesForBody(b) and b.index() != root.index()]
    if bare:
        diagnostics.append(f"links without collision geometry (not checked for collisions): {', '.join(bare)}")
    block.update(end_effector_frame=wrist.body_frame().name())
    rpy = RollPitchYaw(X_tcp.rotation()).vector()
    block["end_effector_offset"] = {
        "xyz": [round(float(v), 4) for v in X_tcp.translation()],
        "rpy_deg": [round(float(np.degrees(v)), 2) for v in rpy],
    }
    block.update(hand_joints=[j.name() for j in hand], hand_open=hand_open, hand_closed=hand_closed, hand_squeeze=squeeze)
    speeds = [float(j.velocity_upper_limits()[0]) for j in hand]
    if hand and all(math.isfinite(v) and v > 0 for v in speeds):
        block["hand_speed"] = [round(v, 4) for v in speeds]
        notes["hand_speed"] = "each finger's velocity limit in the model: the hand closes no faster"
    arm_lower = np.array([j.position_lower_limits()[0] for j in arm])
    arm_upper = np.array([j.position_upper_limits()[0] for j in arm])
    start = np.where(np.isfinite(arm_lower) & np.isfinite(arm_upper), (arm_lower + arm_upper) / 2, 0.0)
    block["start_configuration"] = [round(float(v), 3) for v in start]
    notes["start_configuration"] = "the middle of each joint's range (with a scene, a start_pose replaces it)"
    block["collision_filters"] = overlapping_pairs(plant, scene_graph, context, arm + hand, follow=set_followers, near=PLANNER_CLEARANCE_M)
    if block["collision_filters"]:
        notes["collision_filters"] = (
            f"link pairs in collision, or nearer than the planner's {PLANNER_CLEARANCE_M * 1000:g} mm clearance, "
            f"in at least {ALWAYS_SHARE:.0%} of {COLLISION_SAMPLES} sampled configurations"
        )
    shoulder = shoulder_mount_offset(plant, plant_context, inspector, root.body_frame(), arm[0]) if cut_at and arm else None
    shoulder_in_base = None if shoulder is None else shoulder.tolist()
    return RobotDerivation(block, notes, diagnostics, shoulder_in_base, links=[body.name() for body in bodies])


#: A parallel jaw's pads: its distal boxes whose inner faces lie within this of the innermost (m).
PAD_FACE_M = 0.002
#: An approach or closing axis this close (degrees) to one of the wrist link's axes is snapped to it.
SNAP_DEG = 10.0


def _snapped(axis: np.ndarray, R_W_link: np.ndarray, *, normal_to: np.ndarray | None = None) -> np.ndarray:
    """``axis`` (a unit vector, world), or the nearest of the link's six signed axes when it lies
    within :data:`SNAP_DEG` of it (and, with ``normal_to``, that axis is normal to it)."""
    best = max((sign * R_W_link[:, k] for k in range(3) for sign in (1.0, -1.0)), key=lambda candidate: float(candidate @ axis))
    if normal_to is not None and abs(float(best @ normal_to)) > 1e-6:
        return axis
    return best if float(best @ axis) >= np.cos(np.radians(SNAP_DEG)) else axis


#: A collision mesh whose convex hull exceeds its own volume by this factor is concave for contact.
CONCAVE_HULL_RATIO = 1.3


def _below(body_index, by_parent) -> list:
    """``body_index`` and every body below it."""
    found, stack = [], [body_index]
    while stack:
        index = stack.pop()
        found.append(index)
        stack += [j.child_body().index() for j in by_parent.get(index, [])]
    return found


def _concave_meshes(plant, inspector, body_indices) -> list[tuple[str, float]]:
    """``(link, hull volume / mesh volume)`` of the bodies' mesh collision geometries whose convex
    hull (what Drake's point contact collides) exceeds the mesh by :data:`CONCAVE_HULL_RATIO`."""
    import io

    import trimesh
    from pydrake.geometry import Mesh

    found = []
    for index in body_indices:
        body = plant.get_body(index)
        for geometry in plant.GetCollisionGeometriesForBody(body):
            shape = inspector.GetShape(geometry)
            if not isinstance(shape, Mesh):
                continue
            try:
                source = shape.source()
                if source.is_path():
                    mesh = trimesh.load(str(source.path()), force="mesh")
                else:  # parsed from the cached copy's text: the mesh file held in memory
                    contents = source.in_memory().mesh_file.contents()
                    mesh = trimesh.load(
                        io.BytesIO(contents if isinstance(contents, bytes) else contents.encode()), file_type=source.extension()[1:], force="mesh"
                    )
                volume = abs(float(mesh.volume)) * float(np.prod(shape.scale3()))
                hull = shape.GetConvexHull()
            except Exception:  # a mesh that cannot be measured is not judged
                continue
            hull_volume = sum(hull.area(f) * float(hull.face_normal(f) @ hull.element_centroid(f)) for f in range(hull.num_faces())) / 3.0
            if volume > 1e-12 and hull_volume / volume > CONCAVE_HULL_RATIO:
                found.append((body.name(), hull_volume / volume))
    return found
