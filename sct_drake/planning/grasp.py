"""Does the object fit in the open hand? The ``hand_aperture`` check before activation.

:func:`hand_aperture` measures the open hand's opening from the robot's collision geometry (or takes
``robot.hand_aperture_m``); :func:`grasp_width` is the grasped part's extent along the closing
direction at the grasp via point; :func:`aperture_reason` refuses at A1, with reason
``hand_aperture``, a task whose grasped part is wider. How each is measured: docs/design-notes.md.
"""

from __future__ import annotations

import weakref

import numpy as np
from pydrake.geometry import Box, Capsule, Convex, Cylinder, Ellipsoid, Mesh, Role, Sphere
from pydrake.math import RigidTransform

from sct_drake.planning.connect import Reason

#: Apertures measured, by planning model (the robot does not change).
_APERTURES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
#: How far from the tool centre point a finger is looked for (m).
_SEARCH_M = 1.0


def _finger_bodies(handles) -> set:
    joints = handles.hand_joints + [mimic.joint for mimic in handles.hand_mimics]
    return {joint.child_body().index() for joint in joints}


def _geometries_of(model, bodies: set) -> set:
    plant, inspector = model.plant, model.scene_graph.model_inspector()
    found = set()
    for body in bodies:
        found.update(inspector.GetGeometries(plant.GetBodyFrameIdOrThrow(body), Role.kProximity))
    return found


def _distances_to_point(model, p_W: np.ndarray, geometries: set, context_source=None) -> dict:
    """Signed distance from ``p_W`` to each of ``geometries`` (those whose shape supports it);
    empty when Drake cannot compute it (a vendor mesh with needle-thin triangles near the point
    makes the query throw): the width or the aperture is then unknown, and nothing is refused."""
    query = (context_source or model).query_object()
    try:
        distances = query.ComputeSignedDistanceToPoint(p_W, _SEARCH_M)
    except RuntimeError:
        return {}
    return {d.id_G: float(d.distance) for d in distances if d.id_G in geometries}


class _DefaultPose:
    """The planning model's scene at the plant's default positions, in a context of its own."""

    def __init__(self, model):
        self.context = model.diagram.CreateDefaultContext()
        self._port = model.scene_graph.get_query_output_port()
        self._scene_graph_context = model.scene_graph.GetMyContextFromRoot(self.context)
        self.plant_context = model.plant.GetMyContextFromRoot(self.context)

    def query_object(self):
        return self._port.Eval(self._scene_graph_context)


def measured_hand_aperture(model) -> float | None:
    """The open hand's opening measured from the model (docs/design-notes.md), m; None for a robot
    without fingers or without finger collision geometry."""
    handles = model.handles
    fingers = _geometries_of(model, _finger_bodies(handles))
    if not fingers:
        return None
    scene = _DefaultPose(model)
    p_tcp = handles.end_effector_frame.CalcPoseInWorld(scene.plant_context).translation()
    distances = _distances_to_point(model, p_tcp, fingers, scene)
    return 2.0 * min(distances.values()) if distances else None


def hand_aperture(model) -> float | None:
    """``robot.hand_aperture_m`` if the scenario declares it, else :func:`measured_hand_aperture`
    (computed once per planning model)."""
    declared = model.handles.scenario.robot.hand_aperture_m
    if declared is not None:
        return float(declared)
    if model not in _APERTURES:
        _APERTURES[model] = measured_hand_aperture(model)
    return _APERTURES[model]


def extent_along(shape, R_GW: np.ndarray, u_W: np.ndarray) -> float | None:
    """The width of ``shape`` (in its geometry frame G) along the world direction ``u_W``; None
    for a shape this does not know."""
    u = R_GW @ (u_W / np.linalg.norm(u_W))
    if isinstance(shape, Box):
        return float(np.abs(u) @ np.array([shape.width(), shape.depth(), shape.height()]))
    if isinstance(shape, Cylinder):
        return float(2.0 * shape.radius() * np.sqrt(max(0.0, 1.0 - u[2] ** 2)) + shape.length() * abs(u[2]))
    if isinstance(shape, Sphere):
        return float(2.0 * shape.radius())
    if isinstance(shape, Capsule):
        return float(2.0 * shape.radius() + shape.length() * abs(u[2]))
    if isinstance(shape, Ellipsoid):
        return float(2.0 * np.sqrt((shape.a() * u[0]) ** 2 + (shape.b() * u[1]) ** 2 + (shape.c() * u[2]) ** 2))
    if isinstance(shape, (Convex, Mesh)):
        hull = shape.GetConvexHull()
        projection = [hull.vertex(i) @ u for i in range(hull.num_vertices())]
        return float(max(projection) - min(projection)) if projection else None
    return None


def grasp_via_index(task) -> int | None:
    """The index of the via point at which the task closes the hand (None if it never does)."""
    for state in task.template.states:
        if state.until == "hand_closed":
            return state.to_via
    return None


def grasp_width(model, task, X_grasp: RigidTransform) -> tuple[float, str] | None:
    """(the width of the grasped part along the closing direction at the tool centre point pose
    ``X_grasp``, its body's label), with the objects where the planning context has them; None
    if the grasped body has no geometry of a known shape near the tool centre point."""
    handles = model.handles
    plant = model.plant
    body = plant.GetFrameByName(task.template.object_frame, handles.objects[task.object_id]).body()
    geometries = _geometries_of(model, {body.index()})
    distances = _distances_to_point(model, X_grasp.translation(), geometries)
    if not distances:
        return None
    nearest = min(distances, key=distances.get)
    query = model.query_object()
    inspector = query.inspector()
    R_WG = query.GetPoseInWorld(nearest).rotation().matrix()
    width = extent_along(inspector.GetShape(nearest), R_WG.T, X_grasp.rotation().col(0))
    return (width, handles.body_label(body.index())) if width is not None else None


def aperture_reason(model, task, poses: list[RigidTransform]) -> Reason | None:
    """A ``hand_aperture`` reason if the task grasps a part wider than the hand opens; ``poses``:
    the EE poses of the task's via points (``TaskSpaceRegion.poses``)."""
    index = grasp_via_index(task)
    if index is None:
        return None
    aperture = hand_aperture(model)
    measured = grasp_width(model, task, poses[index])
    if aperture is None or measured is None or measured[0] <= aperture:
        return None
    width, label = measured
    return Reason(
        "hand_aperture",
        f"the {task.object_id} is {width * 1e3:.2f} mm wide where the {task.template.name} task grasps it, "
        f"and the open hand takes {aperture * 1e3:.2f} mm",
        [label],
    )
