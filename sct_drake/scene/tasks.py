"""Task templates (paper sec. VI, Fig. 7) and the object database (sec. III).

A task template is a data file in ``sct_drake/scene/task_templates/``: the TSR origin, the bounds
B^w (eq. 2), the chain of offsets (eq. 7) as named via points, the SCT states, the transition
tolerance and the activation distance (:func:`load_template`). The object database maps object
classes, in a small hierarchy, to templates (:func:`tasks_for_scenario`). No systems or plants.
"""

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
from pydrake.common.yaml import yaml_load_typed
from pydrake.math import RigidTransform, RollPitchYaw

from sct_drake.geometry.tsr import ROW_NAMES, TaskSpaceRegion
from sct_drake.scene.schema import first_mismatch
from sct_drake.scene.settings import Tolerances
from sct_drake.scene.yaml_limits import UNPARSED, check_yaml_file_size, check_yaml_limits, load_plain

TEMPLATES_DIR = Path(__file__).resolve().parent / "task_templates"

# class -> parent class (None for the root)
OBJECT_CLASSES: dict[str, str | None] = {
    "object": None,
    "furniture": "object",
    "table": "furniture",
    "shelf": "furniture",
    "cylindrical_container": "object",
    "mug": "cylindrical_container",
    "container": "cylindrical_container",
    "drawer_handle": "object",
    "drawer_horizontal": "drawer_handle",
    "drawer_vertical": "drawer_handle",
}

# class -> template file name in TEMPLATES_DIR (without .yaml); inherited down the hierarchy.
# A generic cylindrical container is grasped like the tall container.
CLASS_TEMPLATES: dict[str, str] = {
    "cylindrical_container": "container",
    "mug": "mug",
    "container": "container",
    "drawer_horizontal": "drawer_h",
    "drawer_vertical": "drawer_v",
}

CONSTRAINT_KINDS = ("guidance", "region")
#: How a simulation judges the task done: ``lift`` (the object rose ``height_m`` and stayed up for
#: ``hold_s``), ``open`` (the object's sliding joint opened ``distance_m`` and the hand let go),
#: ``reach`` (the SCT's last transition fired: the EE reached the final via point).
SUCCESS_KINDS = ("lift", "open", "reach")
HAND_COMMANDS = ("open", "closed")
TRANSITION_KINDS = ("near", "hand_closed", "hand_open")


def class_ancestry(object_class: str) -> list[str]:
    """``[object_class, parent, ..., "object"]``; raises ValueError for an unknown class."""
    if object_class not in OBJECT_CLASSES:
        raise ValueError(f"unknown object class '{object_class}'")
    chain = []
    current: str | None = object_class
    while current is not None:
        chain.append(current)
        current = OBJECT_CLASSES[current]
    return chain


# --- the YAML schema (documented by the template files themselves) ----------------------------


@dataclass
class _ViaPointSpec:
    name: str = ""
    xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    expected_contact: bool = False


@dataclass
class _StateSpec:
    name: str = ""
    constraint: str = ""
    from_via: str = ""
    to_via: str = ""
    hand: str = "open"
    until: str = "near"


@dataclass
class _ToleranceSpec:
    position_m: float = 0.02
    rotation_rad: float = 0.15


@dataclass
class _BoundsSpec:
    x: list[float] = field(default_factory=lambda: [0.0, 0.0])
    y: list[float] = field(default_factory=lambda: [0.0, 0.0])
    z: list[float] = field(default_factory=lambda: [0.0, 0.0])
    roll: list[float] = field(default_factory=lambda: [0.0, 0.0])
    pitch: list[float] = field(default_factory=lambda: [0.0, 0.0])
    yaw: list[float] = field(default_factory=lambda: [0.0, 0.0])


@dataclass
class _SuccessSpec:
    kind: str = "reach"
    height_m: float = 0.05
    hold_s: float = 2.0
    distance_m: float = 0.10


@dataclass
class _TemplateSpec:
    name: str = ""
    description: str = ""
    object_frame: str = ""
    bounds: _BoundsSpec = field(default_factory=_BoundsSpec)
    via_points: list[_ViaPointSpec] = field(default_factory=list)
    states: list[_StateSpec] = field(default_factory=list)
    transition_tolerance: _ToleranceSpec = field(default_factory=_ToleranceSpec)
    activation_distance_m: float = 0.25
    success: _SuccessSpec = field(default_factory=_SuccessSpec)


# --- validated templates ------------------------------------------------------------------------


@dataclass(frozen=True)
class ViaPoint:
    """One end-effector offset of the chain: X_w'e1 for the first, X_e(j-1)ej after (eq. 7).

    ``expected_contact``: on the path that ends at this via point the hand may touch the target
    object (the grasp itself and what follows it); the planner ignores those contacts.
    """

    name: str
    offset: RigidTransform
    expected_contact: bool


@dataclass(frozen=True)
class StateTemplate:
    """One SCT state.

    ``constraint``: ``guidance`` (the first state: from the activation pose to the entry via point,
    the dashed line of Fig. 3) or ``region`` (the EE moves freely in the TSR region of
    ``from_via``, and along the offset from ``from_via`` to ``to_via``). ``hand``: the hand
    command while in the state. ``until``: the transition, ``near`` (the EE within the tolerance of
    the ``to_via`` frame), ``hand_closed`` or ``hand_open``.
    """

    name: str
    constraint: str
    from_via: int | None
    to_via: int
    hand: str
    until: str


@dataclass(frozen=True)
class TaskTemplate:
    name: str
    description: str
    object_frame: str
    bounds: np.ndarray
    via_points: tuple[ViaPoint, ...]
    states: tuple[StateTemplate, ...]
    position_tolerance: float
    rotation_tolerance: float
    activation_distance: float
    source: str
    success: dict = field(default_factory=lambda: {"kind": "reach"})

    @property
    def offsets(self) -> list[RigidTransform]:
        return [via.offset for via in self.via_points]

    def via_index(self, name: str) -> int:
        for index, via in enumerate(self.via_points):
            if via.name == name:
                return index
        raise KeyError(name)

    def carried(self) -> tuple[int, frozenset[int]] | None:
        """For a task that lifts its object (success ``lift``): the via point where the hand closes
        on it, and the via points the arm then heads to with it held (the states after the
        ``hand_closed`` transition, hand closed). None for other tasks (a drawer is pulled, not
        carried)."""
        if self.success["kind"] != "lift":
            return None
        grasp, carried = None, set()
        for state in self.states:
            if grasp is not None and state.hand == "closed" and state.to_via != state.from_via:
                carried.add(state.to_via)
            if state.until == "hand_closed" and grasp is None:
                grasp = state.to_via
        return None if grasp is None else (grasp, frozenset(carried))

    def tsr(self, X_0w: RigidTransform) -> TaskSpaceRegion:
        """The template's TSR placed at the object frame pose ``X_0w`` (eq. 7)."""
        return TaskSpaceRegion(X_0w, self.bounds, self.offsets, name=self.name)


def _fail(source: str, field_name: str, message: str):
    raise ValueError(f"{source}: field '{field_name}': {message}")


def _finite_list(values, size: int, source: str, field_name: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.shape != (size,):
        _fail(source, field_name, f"expected {size} numbers, got {len(values)}")
    if not np.all(np.isfinite(array)):
        _fail(source, field_name, "holds a value that is not finite")
    return array


def parse_template(data: str, *, source: str = "<string>") -> TaskTemplate:
    """Parses and validates template YAML; raises ValueError naming ``source`` and the field."""
    check_yaml_limits(data, source=source, error=ValueError)
    document = load_plain(data, source=source, error=ValueError)
    mismatch = None if document is UNPARSED else first_mismatch(_TemplateSpec, document)
    if mismatch:  # a scalar where a list belongs names the field
        raise ValueError(f"{source}: {mismatch}")
    try:
        spec = yaml_load_typed(schema=_TemplateSpec, data=data)
    except RuntimeError as error:
        message = str(error).splitlines()[0]
        raise ValueError(f"{source}: {message}") from None
    except Exception as error:
        raise ValueError(f"{source}: malformed template: {' '.join(str(error).split()) or type(error).__name__}") from None
    if not spec.name:
        _fail(source, "name", "is empty")
    if not spec.object_frame:
        _fail(source, "object_frame", "is empty")
    rows = []
    for row in ROW_NAMES:
        values = _finite_list(getattr(spec.bounds, row), 2, source, f"bounds.{row}")
        if values[0] > values[1]:
            _fail(source, f"bounds.{row}", f"min {values[0]:g} > max {values[1]:g}")
        rows.append(values)
    bounds = np.array(rows)
    if not spec.via_points:
        _fail(source, "via_points", "the chain of offsets is empty")
    via_points = []
    names: list[str] = []
    for index, via in enumerate(spec.via_points):
        where = f"via_points[{index}]"
        if not via.name:
            _fail(source, f"{where}.name", "is empty")
        if via.name in names:
            _fail(source, f"{where}.name", f"duplicate via point '{via.name}'")
        xyz = _finite_list(via.xyz, 3, source, f"{where}.xyz")
        rpy = _finite_list(via.rpy_deg, 3, source, f"{where}.rpy_deg")
        names.append(via.name)
        via_points.append(ViaPoint(via.name, RigidTransform(RollPitchYaw(np.radians(rpy)), xyz), bool(via.expected_contact)))
    if not spec.states:
        _fail(source, "states", "no SCT states")
    states = []
    for index, state in enumerate(spec.states):
        where = f"states[{index}]"
        if not state.name:
            _fail(source, f"{where}.name", "is empty")
        if state.constraint not in CONSTRAINT_KINDS:
            _fail(source, f"{where}.constraint", f"unknown constraint '{state.constraint}' (known: {', '.join(CONSTRAINT_KINDS)})")
        if (state.constraint == "guidance") != (index == 0):
            _fail(source, f"{where}.constraint", "the first state, and only it, is the guidance to the entry")
        if state.to_via not in names:
            _fail(source, f"{where}.to_via", f"unknown frame '{state.to_via}' (via points: {', '.join(names)})")
        from_via = None
        if state.constraint == "region":
            if state.from_via not in names:
                _fail(source, f"{where}.from_via", f"unknown frame '{state.from_via}' (via points: {', '.join(names)})")
            from_via = names.index(state.from_via)
            if names.index(state.to_via) not in (from_via, from_via + 1):
                _fail(source, f"{where}.to_via", "must be from_via or the via point after it")
        if state.hand not in HAND_COMMANDS:
            _fail(source, f"{where}.hand", f"unknown hand command '{state.hand}' (known: {', '.join(HAND_COMMANDS)})")
        if state.until not in TRANSITION_KINDS:
            _fail(source, f"{where}.until", f"unknown transition '{state.until}' (known: {', '.join(TRANSITION_KINDS)})")
        states.append(StateTemplate(state.name, state.constraint, from_via, names.index(state.to_via), state.hand, state.until))
    tolerance = spec.transition_tolerance
    for name in ("position_m", "rotation_rad"):
        value = getattr(tolerance, name)
        if not (math.isfinite(value) and value > 0):
            _fail(source, f"transition_tolerance.{name}", f"must be positive, got {value}")
    if not (math.isfinite(spec.activation_distance_m) and spec.activation_distance_m > 0):
        _fail(source, "activation_distance_m", f"must be positive, got {spec.activation_distance_m}")
    if spec.success.kind not in SUCCESS_KINDS:
        _fail(source, "success.kind", f"unknown success kind '{spec.success.kind}' (known: {', '.join(SUCCESS_KINDS)})")
    for name in ("height_m", "hold_s", "distance_m"):
        value = getattr(spec.success, name)
        if not (math.isfinite(value) and value >= 0):
            _fail(source, f"success.{name}", f"must be a number >= 0, got {value}")
    return TaskTemplate(
        name=spec.name,
        description=spec.description,
        object_frame=spec.object_frame,
        bounds=bounds,
        via_points=tuple(via_points),
        states=tuple(states),
        position_tolerance=float(tolerance.position_m),
        rotation_tolerance=float(tolerance.rotation_rad),
        activation_distance=float(spec.activation_distance_m),
        source=source,
        success={"kind": spec.success.kind, "height_m": spec.success.height_m, "hold_s": spec.success.hold_s, "distance_m": spec.success.distance_m},
    )


def load_template(path: str | Path) -> TaskTemplate:
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"task template not found: {path}")
    check_yaml_file_size(path, error=ValueError)
    return parse_template(path.read_text(), source=str(path))


_TEMPLATE_CACHE: dict[str, TaskTemplate] = {}


def template(name: str) -> TaskTemplate:
    """A shipped template by name (``mug``, ``container``, ``drawer_h``, ``drawer_v``)."""
    if name not in _TEMPLATE_CACHE:
        _TEMPLATE_CACHE[name] = load_template(TEMPLATES_DIR / f"{name}.yaml")
    return _TEMPLATE_CACHE[name]


def template_for_class(object_class: str) -> TaskTemplate | None:
    """The template of the nearest class in the ancestry that has one; None for furniture."""
    for ancestor in class_ancestry(object_class):
        if ancestor in CLASS_TEMPLATES:
            return template(CLASS_TEMPLATES[ancestor])
    return None


@dataclass(frozen=True)
class Task:
    """An SCT instantiated for one object: its template, the TSR placed at the object, and the
    tolerances of its transitions and of its planned paths (the scenario's ``control.tolerances``
    with the template's transition tolerance)."""

    object_id: str
    object_class: str
    template: TaskTemplate
    tsr: TaskSpaceRegion
    tolerances: Tolerances = field(default_factory=Tolerances)


def tasks_for_scenario(scenario, frame_pose: Callable[[str, str], RigidTransform]) -> dict[str, Task]:
    """A task for every object of ``scenario`` whose class has a template, keyed by object id.

    ``frame_pose(object_id, frame_name)`` returns the world pose of a frame of that object (for
    instance :meth:`sct_drake.scene.plant.SceneHandles.frame_pose` on a plant context).
    """
    tasks = {}
    for item in scenario.objects:
        task_template = template_for_class(item.object_class)
        if task_template is None:
            continue
        X_0w = frame_pose(item.id, task_template.object_frame)
        tolerances = dataclasses.replace(
            scenario.control.tolerances,
            transition_position_m=task_template.position_tolerance,
            transition_rotation_rad=task_template.rotation_tolerance,
        )
        tasks[item.id] = Task(item.id, item.object_class, task_template, task_template.tsr(X_0w), tolerances)
    return tasks
