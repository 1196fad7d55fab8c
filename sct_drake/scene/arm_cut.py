"""Where an arm cut out of a whole robot (``sct-drake setup --arm``) goes on a mount, and which of
a robot's link pairs overlap by design (``sct-drake setup``'s self-collision matrix).

The robot's torso is cut away (``sct_drake.scene.vendor_urdf``), so the arm is mounted at its
shoulder, the first joint, raised until its first link rests on the mount instead of reaching into
it: the first link's shapes, turned through the first joint's range, lie above the mount's plane.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Box, Capsule, Convex, Cylinder, Ellipsoid, Mesh, Sphere
from pydrake.multibody.tree import PrismaticJoint

#: Configurations sampled for the self-collision matrix, and the share of them in which a pair
#: must collide to be taken as overlapping by design.
COLLISION_SAMPLES = 200
ALWAYS_SHARE = 0.95
#: Positions of the first joint at which its link's shapes are taken (its range, evenly).
JOINT_SAMPLES = 16


def joint_range(joint) -> tuple[float, float]:
    """A 1-DOF joint's limits, or one turn where either is infinite (a continuous joint)."""
    lower, upper = joint.position_lower_limits()[0], joint.position_upper_limits()[0]
    return (float(lower), float(upper)) if np.isfinite(lower) and np.isfinite(upper) else (-np.pi, np.pi)


def set_joint(joint, plant_context, value: float) -> None:
    """A revolute joint's angle or a prismatic joint's translation."""
    if isinstance(joint, PrismaticJoint):
        joint.set_translation(plant_context, value)
    else:
        joint.set_angle(plant_context, value)


def _shape_points(shape) -> np.ndarray:
    """Points whose convex hull holds ``shape`` (its frame): a mesh's hull vertices, a primitive's box."""
    if isinstance(shape, (Mesh, Convex)):
        hull = shape.GetConvexHull()
        return np.array([hull.vertex(i) for i in range(hull.num_vertices())])
    if isinstance(shape, Box):
        half = np.array([shape.width(), shape.depth(), shape.height()]) / 2
    elif isinstance(shape, Cylinder):
        half = np.array([shape.radius(), shape.radius(), shape.length() / 2])
    elif isinstance(shape, Capsule):
        half = np.array([shape.radius(), shape.radius(), shape.length() / 2 + shape.radius()])
    elif isinstance(shape, Sphere):
        half = np.full(3, shape.radius())
    elif isinstance(shape, Ellipsoid):
        half = np.array([shape.a(), shape.b(), shape.c()])
    else:  # a half space or anything unbounded: not a link's shape to rest on
        return np.zeros((0, 3))
    return half * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])


def shoulder_mount_offset(plant, plant_context, inspector, base_frame, first_joint) -> np.ndarray:
    """The place in ``base_frame`` that goes on the mount's origin: the first joint's origin,
    lowered by how far its link's shapes reach below it over the joint's range (the mount's z being
    the base's z)."""
    shoulder = first_joint.frame_on_child().CalcPose(plant_context, base_frame).translation()
    body = first_joint.child_body()
    lower, upper = joint_range(first_joint)
    points = []
    for geometry in plant.GetCollisionGeometriesForBody(body):
        local = _shape_points(inspector.GetShape(geometry))
        if len(local):
            X_BG = inspector.GetPoseInFrame(geometry)
            points.append(local @ X_BG.rotation().matrix().T + X_BG.translation())
    if not points:
        return shoulder
    points = np.vstack(points)
    saved = first_joint.GetOnePosition(plant_context)
    lowest = np.inf
    for q in np.linspace(lower, upper, JOINT_SAMPLES):
        set_joint(first_joint, plant_context, float(q))
        X = body.body_frame().CalcPose(plant_context, base_frame)
        lowest = min(lowest, float(np.min(points @ X.rotation().matrix()[2] + X.translation()[2])))
    set_joint(first_joint, plant_context, saved)
    return shoulder - np.array([0.0, 0.0, max(0.0, shoulder[2] - lowest)])


def overlapping_pairs(plant, scene_graph, context, joints, *, follow=None, near: float = 0.0) -> list[list[str]]:
    """Robot link pairs that collide, or lie nearer than ``near`` (m), in nearly every configuration
    sampled within the limits (``follow``: called after each sample, it puts the ``<mimic>``
    followers where their leaders are). ``near``: the planner's clearance, which a pair that sits
    that close by design (two links joined through a shapeless one: the PR2's elbow and forearm)
    would deny every inverse kinematics."""
    rng = np.random.default_rng(0)
    plant_context = plant.GetMyMutableContextFromRoot(context)
    query_port = scene_graph.get_query_output_port()
    sg_context = scene_graph.GetMyContextFromRoot(context)
    inspector = scene_graph.model_inspector()
    counts: dict = {}
    limits = [(j, *joint_range(j)) for j in joints]
    for _ in range(COLLISION_SAMPLES):
        for joint, lo, hi in limits:
            value = float(rng.uniform(lo, hi))
            set_joint(joint, plant_context, value)
        if follow is not None:
            follow()
        pairs = set()
        query = query_port.Eval(sg_context)
        found = query.ComputeSignedDistancePairwiseClosestPoints(near) if near > 0 else query.ComputePointPairPenetration()
        for pair in found:
            if near > 0 and pair.distance >= near:
                continue
            a = plant.GetBodyFromFrameId(inspector.GetFrameId(pair.id_A)).name()
            b = plant.GetBodyFromFrameId(inspector.GetFrameId(pair.id_B)).name()
            pairs.add(tuple(sorted((a, b))))
        for pair in pairs:
            counts[pair] = counts.get(pair, 0) + 1
    return [list(pair) for pair, n in sorted(counts.items()) if n >= ALWAYS_SHARE * COLLISION_SAMPLES]
