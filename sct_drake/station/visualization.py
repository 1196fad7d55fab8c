"""Meshcat drawings of the planning subsystem's results (paper Figs. 5 and 6).

:func:`draw_tsr_samples`, :func:`draw_refined_constraints` (Fig. 6), :func:`draw_path`,
:func:`highlight_bodies` with :func:`collision_point` and :func:`mark_point`, :func:`draw_suggestion`,
:func:`frame_task`, :func:`show_status` (Meshcat controls), and :func:`start_meshcat` with
:func:`url_note`. What each draws and how bodies are drawn red in a replay: docs/design-notes.md.
"""

from __future__ import annotations

import os

import numpy as np
from pydrake.geometry import Cylinder, Meshcat, MeshcatCone, MeshcatParams, Rgba, Role, Sphere
from pydrake.math import RigidTransform, RotationMatrix

from sct_drake.geometry.tsr import TaskSpaceRegion

TSR_COLOR = Rgba(0.2, 0.5, 1.0, 0.6)
REFINED_COLOR = Rgba(0.0, 0.75, 0.3, 1.0)  # green: not the red of a refusal, nor the mug's
PATH_COLOR = Rgba(1.0, 0.8, 0.0, 1.0)
HIGHLIGHT_COLOR = Rgba(1.0, 0.0, 0.0, 1.0)
TASK_OBJECT_COLOR = Rgba(0.6, 0.35, 0.95, 1.0)  # the task's object: violet, not the red of a reason
POINT_COLOR = Rgba(1.0, 0.0, 1.0, 1.0)
GHOST_COLOR = Rgba(0.2, 0.85, 1.0, 0.35)  # the suggested hand: translucent cyan
ARROW_COLOR = Rgba(0.2, 0.85, 1.0, 1.0)
#: The node under a body's Meshcat path that holds the red copies of its geometry.
HIGHLIGHT_NODE = "sct_drake_highlight"
#: The node under a task object's body that holds its copies in the task's colour.
TASK_NODE = "sct_drake_task_object"
#: Environment variable with a ``web_url_pattern`` for Meshcat behind a proxy (``{host}``, ``{port}``).
URL_PATTERN_VARIABLE = "SCT_DRAKE_MESHCAT_URL"


def draw_tsr_samples(meshcat: Meshcat, tsr: TaskSpaceRegion, *, count: int = 60, seed: int = 0, path: str = "planning/tsr_samples") -> None:
    rng = np.random.default_rng(seed)
    meshcat.Delete(path)
    for index in range(count):
        X = tsr.poses(tsr.sample(rng))[0]
        meshcat.SetObject(f"{path}/{index}", Sphere(0.006), TSR_COLOR)
        meshcat.SetTransform(f"{path}/{index}", RigidTransform(X.translation()))


def _polyline(meshcat: Meshcat, path: str, points: np.ndarray, color: Rgba, width: float = 7.0) -> None:
    """A polyline as tubes ``width`` mm thick (WebGL draws lines one pixel wide whatever their width)."""
    points = np.asarray(points, dtype=float)
    meshcat.Delete(path)
    for index, (start, end) in enumerate(zip(points[:-1], points[1:])):
        length = float(np.linalg.norm(end - start))
        if length < 1e-6:
            continue
        z = (end - start) / length
        x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
        x /= np.linalg.norm(x)
        R = RotationMatrix(np.column_stack([x, np.cross(z, x), z]))
        meshcat.SetObject(f"{path}/{index}", Cylinder(width / 2000.0, length), color)
        meshcat.SetTransform(f"{path}/{index}", RigidTransform(R, (start + end) / 2.0))


def draw_refined_constraints(meshcat: Meshcat, refined: TaskSpaceRegion, *, length: float = 0.25, path: str = "planning/refined_constraints") -> None:
    """Green lines from the object at the refined limits (Fig. 6)."""
    meshcat.Delete(path)
    bounds = refined.bounds
    X_0w = refined.X_0w
    heights = bounds[2]
    count = 0
    if bounds[5, 1] > bounds[5, 0]:  # yaw range: rays at yaw_min and yaw_max, at both heights
        for yaw in bounds[5]:
            for z in heights:
                start = X_0w @ np.array([0.0, 0.0, z])
                direction = X_0w.rotation() @ RotationMatrix.MakeZRotation(yaw) @ np.array([-1.0, 0.0, 0.0])
                _polyline(meshcat, f"{path}/{count}", np.stack([start, start + length * direction]), REFINED_COLOR)
                count += 1
    for row in range(3):  # position ranges: the span of the refined first via point
        if bounds[row, 1] > bounds[row, 0]:
            ends = []
            for value in bounds[row]:
                b = bounds.mean(axis=1)
                b[row] = value
                ends.append(refined.poses(b)[0].translation())
            _polyline(meshcat, f"{path}/{count}", np.stack(ends), REFINED_COLOR, width=9.0)
            count += 1


def draw_path(meshcat: Meshcat, positions: np.ndarray, *, path: str = "planning/path") -> None:
    meshcat.Delete(path)
    if len(positions) >= 2:
        _polyline(meshcat, path, np.asarray(positions), PATH_COLOR, width=4.0)


def _set_visible(meshcat: Meshcat, path: str, visible: bool, time_s: float | None, until_s: float | None = None) -> None:
    """``visible`` now, and with ``time_s`` from that time of the recording on (the opposite before,
    and again from ``until_s`` on if given)."""
    meshcat.SetProperty(path, "visible", visible)
    if time_s is not None:
        animation = meshcat.get_mutable_recording()
        frame = animation.frame(max(float(time_s), animation.start_time()))
        animation.SetProperty(0, path, "visible", not visible)
        animation.SetProperty(frame, path, "visible", visible)
        if until_s is not None:
            animation.SetProperty(max(animation.frame(float(until_s)), frame + 1), path, "visible", not visible)


def _body_geometries(plant, scene_graph, label: str):
    """(Meshcat path of the body relative to the prefix, [(leaf name, shape, X_FG), ...]) of the
    illustration geometry of the body ``model::body``; None if the plant has no such body."""
    model, _, body_name = label.partition("::")
    if not plant.HasModelInstanceNamed(model) or not plant.HasBodyNamed(body_name, plant.GetModelInstanceByName(model)):
        return None
    body = plant.GetBodyByName(body_name, plant.GetModelInstanceByName(model))
    inspector = scene_graph.model_inspector()
    frame_id = plant.GetBodyFrameIdOrThrow(body.index())
    geometries = [
        (inspector.GetName(g).replace("::", "/"), inspector.GetShape(g), inspector.GetPoseInFrame(g))
        for g in inspector.GetGeometries(frame_id, Role.kIllustration)
    ]
    return inspector.GetName(frame_id).replace("::", "/"), geometries


def highlight_bodies(
    meshcat: Meshcat,
    labels: list[str],
    plant,
    scene_graph,
    *,
    prefix: str = "illustration",
    time_s: float | None = None,
    until_s: float | None = None,
    on: bool = True,
    color: Rgba = HIGHLIGHT_COLOR,
    node: str = HIGHLIGHT_NODE,
) -> None:
    """Draws the bodies named ``model::body`` red (``on=False``: as they were). ``plant`` and
    ``scene_graph``: a plant built from the scenario that Meshcat shows (the planning model's
    will do: the same names). ``time_s``: red from this time of the recording on, and ``until_s``
    as they were again from then on (publish the recording again afterwards:
    ``meshcat.PublishRecording()``). ``color`` and ``node``: another colour, in copies under another node."""
    for label in labels:
        found = _body_geometries(plant, scene_graph, label)
        if found is None:
            continue
        body_path, geometries = found
        for leaf, shape, X_FG in geometries:
            copy = f"/drake/{prefix}/{body_path}/{node}/{leaf}"
            if on:
                meshcat.SetObject(copy, shape, color)
                meshcat.SetTransform(copy, X_FG)
            _set_visible(meshcat, f"/drake/{prefix}/{body_path}/{leaf}", not on, time_s, until_s)
            _set_visible(meshcat, copy, on, time_s, until_s)


def tint_task_objects(meshcat: Meshcat, model, object_ids) -> None:
    """The bodies of the task objects ``object_ids`` drawn in :data:`TASK_OBJECT_COLOR` (copies
    that move with them, as :func:`highlight_bodies` draws): red stays for the bodies of a reason.
    ``model``: a ``PlanningModel`` of the scenario shown."""
    handles = model.handles
    labels = [
        handles.body_label(index) for object_id in object_ids if object_id in handles.objects for index in sorted(handles.object_bodies(object_id))
    ]
    highlight_bodies(meshcat, labels, model.plant, model.scene_graph, color=TASK_OBJECT_COLOR, node=TASK_NODE)


def collision_point(model, q_full: np.ndarray, q_arm: np.ndarray | None, labels: list[str]) -> np.ndarray | None:
    """Where the bodies ``labels`` of a collision reason touch, on ``model`` (a
    ``PlanningModel``) at configuration ``q_full`` with the arm at ``q_arm`` (the last
    configuration of the planned path before the failure): the middle of the deepest penetration
    between two of them, else of their closest points (within 0.1 m). A context of its own: the
    planner's is not touched."""
    plant, handles = model.plant, model.handles
    context = model.diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, np.asarray(q_full, dtype=float))
    if q_arm is not None and len(q_arm):
        handles.set_arm_positions(plant_context, np.asarray(q_arm, dtype=float))
    query = model.scene_graph.get_query_output_port().Eval(model.scene_graph.GetMyContextFromRoot(context))
    inspector = query.inspector()
    wanted = set(labels)

    def pair_of(id_A, id_B) -> bool:
        names = {handles.body_label(plant.GetBodyFromFrameId(inspector.GetFrameId(g)).index()) for g in (id_A, id_B)}
        return len(names) == 2 and names <= wanted

    deepest = [pair for pair in query.ComputePointPairPenetration() if pair_of(pair.id_A, pair.id_B)]
    if deepest:
        pair = max(deepest, key=lambda pair: pair.depth)
        return (pair.p_WCa + pair.p_WCb) / 2.0
    closest = [pair for pair in query.ComputeSignedDistancePairwiseClosestPoints(0.1) if pair_of(pair.id_A, pair.id_B)]
    if not closest:
        return None
    pair = min(closest, key=lambda pair: pair.distance)
    return (query.GetPoseInWorld(pair.id_A) @ pair.p_ACa + query.GetPoseInWorld(pair.id_B) @ pair.p_BCb) / 2.0


def mark_point(meshcat: Meshcat, p_W, *, path: str = "explanation/collision_point", time_s: float | None = None) -> None:
    """A magenta ball with a pin standing on it at ``p_W`` (shown from ``time_s`` of the recording on)."""
    p_W = np.asarray(p_W, dtype=float)
    meshcat.SetObject(f"{path}/ball", Sphere(0.02), POINT_COLOR)
    meshcat.SetTransform(f"{path}/ball", RigidTransform(p_W))
    meshcat.SetObject(f"{path}/pin", Cylinder(0.005, 0.12), POINT_COLOR)
    meshcat.SetTransform(f"{path}/pin", RigidTransform(p_W + [0.0, 0.0, 0.06]))
    for node in ("ball", "pin"):
        _set_visible(meshcat, f"/drake/{path}/{node}", True, time_s)


def draw_suggestion(
    meshcat: Meshcat, model, q_full: np.ndarray, q_arm, *, path: str = "explanation/suggestion", time_s: float | None = None
) -> list[str]:
    """The fallback's suggestion (``sct_drake.planning.fallback``): a translucent ghost of the
    hand (the illustration geometry of every hand body, or of the EE's body if the robot has no
    hand) at arm configuration ``q_arm`` (the suggestion's ``q``), and an arrow from the hand
    where it is in ``q_full`` to the suggested EE position. ``model``: a ``PlanningModel`` of the
    scenario (a context of its own; the planner's is not touched). ``time_s``: shown from this
    time of a recording on (publish it again afterwards). Returns the drawn nodes (the leaves:
    their groups stay visible, so that hiding a leaf later hides only it). The demo and teleop
    call it."""
    plant, handles = model.plant, model.handles
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.asarray(q_full, dtype=float))
    p_from = handles.end_effector_frame.CalcPoseInWorld(context).translation()
    handles.set_arm_positions(context, np.asarray(q_arm, dtype=float))
    p_to = handles.end_effector_frame.CalcPoseInWorld(context).translation()
    inspector = model.scene_graph.model_inspector()
    bodies = sorted(handles.hand_bodies) or [handles.end_effector_frame.body().index()]
    meshcat.Delete(path)
    nodes = []
    for body_index in bodies:
        body = plant.get_body(body_index)
        X_WB = plant.EvalBodyPoseInWorld(context, body)
        for k, geometry in enumerate(inspector.GetGeometries(plant.GetBodyFrameIdOrThrow(body_index), Role.kIllustration)):
            node = f"{path}/ghost/{body.name()}_{k}"
            meshcat.SetObject(node, inspector.GetShape(geometry), GHOST_COLOR)
            meshcat.SetTransform(node, X_WB @ inspector.GetPoseInFrame(geometry))
            nodes.append(node)
    length = float(np.linalg.norm(p_to - p_from))
    if length > 0.01:  # the arrow: a shaft from the hand and a cone whose tip is at the suggestion
        direction = (p_to - p_from) / length
        head = min(0.04, 0.5 * length)
        x = np.cross(direction, [1.0, 0.0, 0.0] if abs(direction[0]) < 0.9 else [0.0, 1.0, 0.0])
        x /= np.linalg.norm(x)
        R = RotationMatrix(np.column_stack([x, np.cross(direction, x), direction]))
        meshcat.SetObject(f"{path}/arrow/shaft", Cylinder(0.004, length - head), ARROW_COLOR)
        meshcat.SetTransform(f"{path}/arrow/shaft", RigidTransform(R, p_from + direction * (length - head) / 2.0))
        R_tip = RotationMatrix(np.column_stack([x, -np.cross(direction, x), -direction]))  # the cone opens along its +z
        meshcat.SetObject(f"{path}/arrow/head", MeshcatCone(head, 0.012, 0.012), ARROW_COLOR)
        meshcat.SetTransform(f"{path}/arrow/head", RigidTransform(R_tip, p_to))
        nodes += [f"{path}/arrow/shaft", f"{path}/arrow/head"]
    for node in nodes:
        _set_visible(meshcat, f"/drake/{node}", True, time_s)
    return nodes


def ee_positions(model, q_full: np.ndarray, joint_path) -> np.ndarray:
    """The EE positions along an arm ``joint_path`` of ``model`` (a ``PlanningModel``) from
    configuration ``q_full``, in a context of its own."""
    plant, handles = model.plant, model.handles
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.asarray(q_full, dtype=float))
    positions = []
    for q in joint_path:
        handles.set_arm_positions(context, q)
        positions.append(handles.end_effector_frame.CalcPoseInWorld(context).translation())
    return np.array(positions).reshape(-1, 3)


def draw_plan(meshcat: Meshcat, planner, plan, q_full: np.ndarray, *, time_s: float | None = None, samples: int = 60):
    """What one activation request decided (``plan``: a ``PlanResult`` of ``planner``, a
    ``PlanningSubsystem``, from ``q_full``): the task's TSR samples, the refined constraints if
    feasible, the planned path (up to the failure), and for a refused collision the bodies red and
    the colliding point. ``time_s``: when, in a recording, the refusal shows. Returns the colliding
    point or None."""
    task = plan.sct.task if plan.sct is not None else planner.tasks()[plan.task_id]
    draw_tsr_samples(meshcat, task.tsr, count=samples)
    meshcat.Delete("planning/refined_constraints")
    if plan.refinement is not None:
        draw_refined_constraints(meshcat, plan.refinement.refined_tsr)
    joint_path = plan.feasibility.joint_path
    draw_path(meshcat, ee_positions(planner.model, q_full, joint_path))
    reason = plan.reason
    if plan.feasible or reason is None or not reason.bodies:
        return None
    highlight_bodies(meshcat, reason.bodies, planner.model.plant, planner.model.scene_graph, time_s=time_s)
    point = collision_point(planner.model, q_full, joint_path[-1] if joint_path else None, reason.bodies) if reason.kind == "collision" else None
    if point is not None:
        mark_point(meshcat, point, time_s=time_s)
    return point


def clear_plan(meshcat: Meshcat, planner, plan) -> None:
    """Removes what :func:`draw_plan` drew for ``plan``."""
    for path in ("planning", "explanation"):
        meshcat.Delete(path)
    if plan is not None and plan.reason is not None and plan.reason.bodies:
        highlight_bodies(meshcat, plan.reason.bodies, planner.model.plant, planner.model.scene_graph, on=False)
        for label in plan.reason.bodies:
            found = _body_geometries(planner.model.plant, planner.model.scene_graph, label)
            if found is not None:
                meshcat.Delete(f"/drake/illustration/{found[0]}/{HIGHLIGHT_NODE}")


def frame_task(
    meshcat: Meshcat,
    p_target,
    *,
    p_hand=None,
    p_from=(0.0, 0.0, 0.9),
    distance: float | None = None,
    azimuth_deg: float = -45.0,
    elevation_deg: float = 28.0,
    shift: float = 0.1,
) -> None:
    """Points the camera at ``p_target`` (the task's object), from ``distance`` behind it as seen
    from ``p_from`` (the user in the wheelchair), turned ``azimuth_deg`` about the vertical and
    raised ``elevation_deg``. With ``p_hand`` (where the hand starts) the camera looks at the middle
    of the hand and the object, as close as frames both (a grasp and a lift of a few cm stay
    visible); default distance without it 1.15 m."""
    p_target, p_from = np.asarray(p_target, dtype=float), np.asarray(p_from, dtype=float)
    if p_hand is not None:
        p_hand = np.asarray(p_hand, dtype=float)
        if distance is None:  # the pair spans about half of the view's width
            distance = float(np.clip(0.45 + 2.0 * np.linalg.norm(p_hand - p_target), 0.6, 1.2))
        p_target = (p_target + p_hand) / 2.0
    distance = 1.15 if distance is None else distance
    back = p_from - p_target
    heading = np.arctan2(back[1], back[0]) + np.radians(azimuth_deg)
    elevation = np.radians(elevation_deg)
    offset = distance * np.array([np.cos(elevation) * np.cos(heading), np.cos(elevation) * np.sin(heading), np.sin(elevation)])
    # Camera and target moved to the left by ``shift`` of the distance: the scene sits right of the
    # middle, beside the caption box (top left), not under it.
    left = np.cross([0.0, 0.0, 1.0], -offset / np.linalg.norm(offset))
    left = shift * distance * left / max(np.linalg.norm(left), 1e-9)
    meshcat.SetCameraPose(p_target + offset + left, p_target + left)


def frame_scene(meshcat: Meshcat, target=(0.75, -0.45, 0.75), camera=(-0.35, -2.1, 1.55)) -> None:
    """Points the Meshcat camera at the workspace in front of the wheelchair."""
    meshcat.SetCameraPose(np.asarray(camera, dtype=float), np.asarray(target, dtype=float))


def status_lines(text: str, width: int = 36) -> list[str]:
    """``text`` wrapped into lines that a Meshcat control shows whole (about 36 characters)."""
    lines: list[str] = []
    for paragraph in text.split("\n"):
        line = ""
        for word in paragraph.split():
            if line and len(line) + 1 + len(word) > width:
                lines.append(line)
                line = word
            else:
                line = f"{line} {word}" if line else word
        lines.append(line)
    return [line for line in lines if line]


def show_status(meshcat: Meshcat, text: str, *, previous: list | None = None) -> list[str]:
    """Shows ``text`` as controls of the Meshcat page, one per line (removing the ``previous``
    ones, if given; the list then holds the new ones). Returns the lines."""
    for name in list(previous or ()):
        try:
            meshcat.DeleteButton(name)
        except RuntimeError:
            pass
    if previous is not None:
        previous.clear()
    shown = []
    for line in status_lines(text):
        while line in shown or line in meshcat.GetButtonNames():
            line += " "  # Meshcat's controls are named by their text: keep them apart
        meshcat.AddButton(line)
        shown.append(line)
    if previous is not None:
        previous.extend(shown)
    return shown


def start_meshcat(port: int = 0, *, host: str = "127.0.0.1") -> Meshcat:
    """A Meshcat server listening on ``host`` (this machine only by default: Drake's Meshcat checks
    no one's right to connect, so a live session puts ``sct_drake.station.live.LiveGate`` in front of it);
    with ``SCT_DRAKE_MESHCAT_URL`` set (a ``web_url_pattern`` such as
    ``https://hub.example.org/user/me/proxy/{port}/`` for jupyter-server-proxy) its
    ``web_url()`` is that address, the one a browser on another machine uses."""
    params = MeshcatParams(host=host, port=port)
    pattern = os.environ.get(URL_PATTERN_VARIABLE)
    if pattern:
        params.web_url_pattern = pattern
    return Meshcat(params)


def url_note(meshcat: Meshcat) -> str:
    """The live URL, and what a remote user needs to open it."""
    url = meshcat.web_url()
    if os.environ.get(URL_PATTERN_VARIABLE):
        return f"Meshcat: {url} (from {URL_PATTERN_VARIABLE})"
    return (
        f"Meshcat: {url} (localhost: on a remote Jupyter forward the port, `ssh -L {meshcat.port()}:localhost:{meshcat.port()} HOST`, "
        f"or set {URL_PATTERN_VARIABLE}='https://HOST/user/NAME/proxy/{{port}}/' for jupyter-server-proxy before starting Meshcat)"
    )
