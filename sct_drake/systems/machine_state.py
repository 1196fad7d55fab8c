"""The SCT state machine's run-time state (:class:`MachineState`) and its mode.

All run-time state of :class:`~sct_drake.systems.shared_control.SharedControlStateMachine` is one
abstract state value of this type, replaced only in the machine's periodic update.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform

from sct_drake.systems.recheck import RecheckState


class Mode(enum.Enum):
    DEFAULT = 0
    ACTIVE = 1


@dataclass(frozen=True)
class WallsState:
    """The virtual walls' hold on the commanded pose (``sct_drake.planning.walls``): ``held_s`` of
    simulated time in all, ``count`` of holds, ``holding`` now, the pair that held it last and its
    distance (m) at the look-ahead."""

    held_s: float = 0.0
    count: int = 0
    holding: bool = False
    pair: tuple | None = None
    distance_m: float | None = None
    stopped: bool = False  # held by a stop: the command at the measured pose where the stop began
    #: The arm configuration at the hold's start, the impedance controller's null-space posture
    #: while held and until no body is within the margin (the elbow does not drift on into the wall).
    posture: tuple | None = None

    def summary(self) -> dict:
        return {
            "held_s": self.held_s,
            "count": self.count,
            "holding": self.holding,
            "pair": list(self.pair) if self.pair else None,
            "distance_m": self.distance_m,
            "posture": list(self.posture) if self.posture is not None else None,
        }


@dataclass(frozen=True)
class MachineState:
    """The abstract state of :class:`SharedControlStateMachine` (immutable; replaced in updates).

    ``sct``: the instantiated SCT of the active task (the last one activated; None before any);
    ``plans``: every plan result (``PlanOutcome``) of this run, in order.
    """

    mode: Mode = Mode.DEFAULT
    X_command: RigidTransform = field(default_factory=RigidTransform)
    hand_closed: bool = False
    sct: object | None = None
    state_index: int = 0
    b: tuple = ()
    progress: float = 0.0
    reason: dict | None = None
    refused: tuple = ()  # ((task_id, EE position, object and obstacle positions), ...); positions as tuples
    activations: int = 0
    completed: int = 0
    visited: tuple = ()  # SCT state names, in order
    done_tasks: tuple = ()  # tasks completed: not offered again
    plans: tuple = ()  # every plan result, in order
    faults: tuple = ()  # ((kind, count), ...) of the bad input samples seen
    pending: object | None = None  # a PendingRefinement of the active SCT (sct_drake.systems.activation)
    activation_latency_s: float | None = None  # wall time of the last activation request
    refinement_ready_s: float | None = None  # from the last activation to its refined region
    update_histogram: tuple = ()  # wall time of the updates (activation.record_update_time)
    update_max_ms: float = 0.0
    recheck: RecheckState = field(default_factory=RecheckState)  # re-checks while active (sct_drake.systems.recheck)
    guidance: object | None = None  # a GuidanceState after a refusal (sct_drake.systems.guidance)
    walls: WallsState = field(default_factory=WallsState)  # the virtual walls' holds outside a task

    def __deepcopy__(self, memo) -> "MachineState":
        return self  # an immutable value: copies share it


_STATE_FIELDS = frozenset(f.name for f in dataclasses.fields(MachineState))


def replace(state, **changes):
    """``dataclasses.replace``, fast for a :class:`MachineState` (the machine makes several per
    period; it has no ``__post_init__``, so copying its fields is all ``__init__`` would do)."""
    if type(state) is not MachineState:
        return dataclasses.replace(state, **changes)
    if not changes.keys() <= _STATE_FIELDS:
        raise TypeError(f"MachineState has no field {sorted(changes.keys() - _STATE_FIELDS)}")
    new = object.__new__(MachineState)
    new.__dict__.update(state.__dict__)
    new.__dict__.update(changes)
    return new


def after_walls_verdict(
    state: MachineState, verdict, *, q_arm, X_measured: RigidTransform, X_before: RigidTransform, period: float, near
) -> MachineState:
    """The state after the virtual walls' verdict (``sct_drake.planning.walls.WallVerdict``) on its
    new command ``state.X_command`` (``X_before``: the previous one; ``near()``: whether a body is
    within the margin now, asked only while a hold posture is kept)."""
    walls = state.walls
    if verdict.leash:  # the command waits for the arm
        return replace(state, X_command=X_before)
    if verdict.allowed:
        if not walls.holding and walls.posture is None:
            return state
        posture = walls.posture if walls.posture is not None and near() else None
        return replace(state, walls=replace(walls, holding=False, stopped=False, posture=posture))
    posture = walls.posture if walls.posture is not None else tuple(q_arm)
    held = replace(
        walls,
        held_s=walls.held_s + period,
        count=walls.count + (0 if walls.holding else 1),
        holding=True,
        pair=verdict.pair,
        distance_m=verdict.distance_m,
        stopped=verdict.stop,
        posture=posture,
    )
    # A stop puts the command where the arm is (once: then it holds there); a refused step keeps the previous command.
    return replace(state, X_command=X_measured if verdict.stop and not walls.stopped else X_before, walls=held)


def refusals_with(state: MachineState, task_id: str, X_measured: RigidTransform, objects: np.ndarray) -> tuple:
    """``state.refused`` with ``task_id`` (re)recorded at the EE position and object and obstacle positions now."""
    record = (task_id, tuple(X_measured.translation()), tuple(map(tuple, objects)))
    return tuple(r for r in state.refused if r[0] != task_id) + (record,)


def refused_here(
    state: MachineState, task_id: str, X_measured: RigidTransform, objects: np.ndarray, *, retry_distance_m: float, move_m: float
) -> bool:
    """Whether ``task_id`` was refused with the EE within ``retry_distance_m`` of where it is and
    every object and obstacle within ``move_m`` of where they are: not asked again."""
    for refused_task, position, refused_objects in state.refused:
        if refused_task != task_id:
            continue
        refused_objects = np.array(refused_objects).reshape(-1, 3)
        moved = np.linalg.norm(X_measured.translation() - np.array(position)) >= retry_distance_m
        scene_changed = refused_objects.shape != objects.shape or np.max(np.linalg.norm(refused_objects - objects, axis=1), initial=0.0) > move_m
        return not (moved or scene_changed)
    return False
