"""Guidance to the fallback's suggestion in the default mode (the paper's sec. VI-D
and VII future work: "fallback options ... in case a task is unfeasible").

After a refusal (with ``guidance`` on) the fallback search (``sct_drake.planning.fallback``) runs off
the control loop by the refinement policy; a :class:`GuidanceState` then goes through the phases
``searching``, ``none``, ``offered`` and ``guiding``: the ``guide`` button leads the commanded pose
along a straight line to the suggestion at the user's pace, and arrival (at rest, within the
transition tolerance) drops the refusal so the task is checked again. :class:`GuidancePosture` holds
the suggestion's configuration as the null-space posture from the press on.
The phases, the posture and the measurements behind them: docs/design-notes.md.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import Context, LeafSystem

from sct_drake.control.faults import BUTTONS_INVALID
from sct_drake.geometry.interpolation import slerp_pose
from sct_drake.geometry.so3 import rotation_angle
from sct_drake.systems.activation import ActivationPolicy

#: Simulated seconds from a refusal to its suggestion with the ``deferred`` policy (the search's
#: budget is 1 s median, 3 s at most).
SEARCH_DELAY_S = 1.0
#: The EE is at rest when it moved less than this fraction of the speed limits' step (the
#: linear and the angular limit times the period) since the last update: 2 mm/s and 0.01 rad/s
#: at the default 0.1 m/s and 0.5 rad/s.
REST_FRACTION = 0.02
SEARCHING, NONE, OFFERED, GUIDING = "searching", "none", "offered", "guiding"


@dataclass(frozen=True)
class GuidanceState:
    """The guidance of one refused task (docs/design-notes.md); immutable, replaced in updates.

    ``suggestion``: the fallback's ``Suggestion`` (``pose``, ``to_json()``); ``tolerances``: the
    task's (``at_goal``); ``X_start``: where the command was when the guidance started;
    ``X_measured``: the measured EE at the last update at full progress (for the rest test);
    ``search_s``: from the refusal to the search's answer (simulated s if deferred, wall s if
    background); ``guide_held``: the button at the last update (a press is its rising edge)."""

    task_id: str
    phase: str
    pending: object | None = None
    suggestion: object | None = None
    reason: str | None = None
    tolerances: object | None = None
    X_start: RigidTransform | None = None
    X_measured: RigidTransform | None = None  # the measured EE at the last update with the progress at 1
    progress: float = 0.0
    guide_held: bool = False
    search_s: float | None = None
    left: int = 0  # how often the user left the guidance

    def __deepcopy__(self, memo) -> "GuidanceState":
        return self  # immutable (the pending search's future is a shared handle)

    def summary(self) -> dict:
        """``status["guidance"]``: the phase, the task, the progress, why there is no suggestion."""
        return {
            "phase": self.phase,
            "task": self.task_id,
            "progress": self.progress,
            "reason": self.reason,
            "search_s": self.search_s,
            "left": self.left,
        }


def guide_pressed(port, context, faults: list) -> bool:
    """The ``guide`` input: not connected or not finite (a fault) is not pressed."""
    if not port.HasValue(context):
        return False
    value = float(port.Eval(context)[0])
    if not np.isfinite(value):
        faults.append(BUTTONS_INVALID)
        return False
    return value >= 0.5


class Guidance:
    """The guidance's steps, called by the state machine in the default mode (docs/design-notes.md)."""

    def __init__(
        self, policy: ActivationPolicy, *, period: float, max_linear_speed: float, max_angular_speed: float, delay_s: float = SEARCH_DELAY_S
    ):
        for what in ("planner", "_worker_planner"):
            planner = getattr(policy, what, None)
            if planner is not None and not callable(getattr(planner, "suggest", None)):
                raise ValueError("guidance needs planners with suggest(task_id, q_full) (the fallback search)")
        self._policy = policy
        self.period = period
        self.max_linear_speed = max_linear_speed
        self.max_angular_speed = max_angular_speed
        self.delay_s = delay_s

    @staticmethod
    def holds(guidance: GuidanceState | None, task_id: str) -> bool:
        """Whether ``task_id`` is not to be re-checked now: it is being guided to its suggestion."""
        return guidance is not None and guidance.phase == GUIDING and guidance.task_id == task_id

    def refused(self, task_id: str, q_full: np.ndarray, tolerances, now: float) -> GuidanceState:
        """A new search for ``task_id``, refused at configuration ``q_full`` (copied)."""
        q = np.array(q_full, dtype=float)
        pending = self._policy.off_loop(lambda planner: planner.suggest(task_id, q), now, delay_s=self.delay_s)
        return GuidanceState(task_id, SEARCHING, pending=pending, tolerances=tolerances)

    def _length(self, X_start: RigidTransform, X_goal: RigidTransform) -> float:
        """The guidance's duration at full deflection (s)."""
        return max(
            float(np.linalg.norm(X_goal.translation() - X_start.translation())) / self.max_linear_speed,
            rotation_angle(X_start.rotation(), X_goal.rotation()) / self.max_angular_speed,
        )

    def step(
        self,
        g: GuidanceState | None,
        *,
        axes: np.ndarray,
        guide: bool,
        abort: bool,
        X_command: RigidTransform,
        X_measured: RigidTransform,
        now: float,
    ) -> tuple[GuidanceState | None, RigidTransform | None, bool]:
        """``(guidance, command, arrived)`` after one update: ``command`` is the guided pose (None:
        the user's own twist commands this update); ``arrived``: the guidance ended there."""
        if g is None:
            return None, None, False
        if g.phase == SEARCHING:
            ready = self._policy.ready(g.pending, now)
            if ready is None:
                return replace(g, guide_held=guide), None, False
            result, after = ready
            suggestion = getattr(result, "suggestion", None)
            if suggestion is None:
                reason = getattr(result, "reason", None) or "the fallback search failed"
                return replace(g, phase=NONE, pending=None, reason=reason, search_s=after, guide_held=guide), None, False
            return replace(g, phase=OFFERED, pending=None, suggestion=suggestion, search_s=after, guide_held=guide), None, False
        if g.phase == OFFERED:
            if guide and not g.guide_held:
                return replace(g, phase=GUIDING, X_start=RigidTransform(X_command), progress=0.0, guide_held=True), X_command, False
            return replace(g, guide_held=guide), None, False
        if g.phase != GUIDING:
            return replace(g, guide_held=guide), None, False
        if abort or axes[0] < 0.0 or np.any(axes[1:] != 0.0):  # any other input: the user's own command, at once
            return replace(g, phase=OFFERED, X_start=None, X_measured=None, progress=0.0, guide_held=guide, left=g.left + 1), None, False
        X_goal = g.suggestion.pose
        length = self._length(g.X_start, X_goal)
        progress = 1.0 if length <= 1e-9 else min(g.progress + float(axes[0]) * self.period / length, 1.0)
        X = slerp_pose(g.X_start, X_goal, progress)
        if progress < 1.0:
            return replace(g, progress=progress, guide_held=guide), X, False
        X_before, g = g.X_measured, replace(g, progress=progress, guide_held=guide, X_measured=RigidTransform(X_measured))
        position_error = float(np.linalg.norm(X_goal.translation() - X_measured.translation()))
        if g.tolerances.at_goal(position_error, rotation_angle(X_goal.rotation(), X_measured.rotation())) and self._at_rest(X_before, X_measured):
            return None, X, True
        return g, X, False

    def _at_rest(self, X_before: RigidTransform | None, X_now: RigidTransform) -> bool:
        """Whether the EE moved less than :data:`REST_FRACTION` of the speed limits' step from
        ``X_before`` (the last update's; None: not measured yet) to ``X_now``."""
        if X_before is None:
            return False
        moved = float(np.linalg.norm(X_now.translation() - X_before.translation()))
        turned = rotation_angle(X_before.rotation(), X_now.rotation())
        return moved < REST_FRACTION * self.max_linear_speed * self.period and turned < REST_FRACTION * self.max_angular_speed * self.period

    # -- the state machine's hooks (on its MachineState: fields guidance, X_command, refused, visited)
    def before_check(self, state, *, axes, guide: bool, abort: bool, X_measured: RigidTransform, now: float):
        """``(state, guided)`` before the default mode's step: the guidance's command in
        ``X_command`` if ``guided`` (the user's twist is then not applied); on arrival the refusal
        of the task is dropped, so the default step checks it again."""
        g = state.guidance
        guidance, X, arrived = self.step(g, axes=axes, guide=guide, abort=abort, X_command=state.X_command, X_measured=X_measured, now=now)
        state = replace(state, guidance=guidance)
        if X is not None:
            state = replace(state, X_command=X)
        if arrived:
            state = replace(state, refused=tuple(r for r in state.refused if r[0] != g.task_id), visited=state.visited + ("guided",))
        return state, X is not None

    def after_check(self, state, plans_before: int, q_full: np.ndarray, now: float, *, activated: bool, tasks_at):
        """The state after the default mode's step: an activation ends the guidance, a new refusal
        starts a search (``tasks_at``: the planner's, for the task's tolerances)."""
        if activated:
            return replace(state, guidance=None)
        if len(state.plans) > plans_before and state.reason is not None:
            task_id = state.reason["task"]
            return replace(state, guidance=self.refused(task_id, q_full, tasks_at(q_full)[task_id].tolerances, now))
        return state


class NullspacePosture(LeafSystem):
    """The impedance controller's null-space posture: ``q_default`` (the scenario's start
    configuration); with guidance the suggestion's ``q`` from the first update that sees the state
    machine guiding to it (its ``status``: ``guidance.phase`` is ``guiding`` and ``suggestion.q``
    is given), held after; and while the virtual walls hold the arm (``status["walls"]["posture"]``)
    that configuration, so that the elbow does not drift on into a wall while the hand is held.

    Sampled every ``period`` (the state machine's) in a discrete update, so the posture follows the
    status one period later; the output is the discrete state itself (no Python call per plant step).

    .. pydrake_system::

        name: NullspacePosture
        input_ports:
        - status
        output_ports:
        - nullspace_posture
    """

    def __init__(self, q_default, *, period: float):
        super().__init__()
        q_default = np.asarray(q_default, dtype=float)
        if q_default.ndim != 1 or not np.all(np.isfinite(q_default)):
            raise ValueError(f"q_default must be a finite vector of arm joint positions, got {q_default!r}")
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"period must be a finite number of seconds > 0, got {period}")
        self._size = len(q_default)
        self._status_port = self.DeclareAbstractInputPort("status", AbstractValue.Make({}))
        self._posture_index = self.DeclareDiscreteState(q_default)  # what the controller gets
        self._base_index = self.DeclareDiscreteState(q_default)  # the default or guided posture
        self.DeclareStateOutputPort("nullspace_posture", self._posture_index)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    def _valid(self, q) -> np.ndarray | None:
        try:
            q = np.asarray(q if q is not None else (), dtype=float)
        except (TypeError, ValueError):
            return None
        return q if q.shape == (self._size,) and np.all(np.isfinite(q)) else None

    def walls_posture(self, status: dict) -> np.ndarray | None:
        """The configuration the virtual walls hold the arm in (``status["walls"]["posture"]``), or None."""
        walls = status.get("walls")
        return self._valid(walls.get("posture")) if isinstance(walls, dict) else None

    def guided_posture(self, status: dict) -> np.ndarray | None:
        """The suggestion's ``q`` if ``status`` is guiding to it (and ``q`` is valid), else None."""
        guidance, suggestion = status.get("guidance"), status.get("suggestion")
        if not guidance or guidance.get("phase") != GUIDING or not suggestion:
            return None
        return self._valid(suggestion.get("q", ()))

    def _update(self, context: Context, discrete_state) -> None:
        if not self._status_port.HasValue(context):
            return
        status = self._status_port.Eval(context)
        guided = self.guided_posture(status)
        if guided is not None:
            discrete_state.get_mutable_vector(self._base_index).SetFromVector(guided)
        walls = self.walls_posture(status)
        base = discrete_state.get_vector(self._base_index).get_value()
        discrete_state.get_mutable_vector(self._posture_index).SetFromVector(walls if walls is not None else base)


#: The null-space posture system under its earlier name.
GuidancePosture = NullspacePosture
