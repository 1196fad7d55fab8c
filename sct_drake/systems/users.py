"""Simulated users as joystick sources: a goal-directed driver whose command passes through
impairments (:mod:`sct_drake.systems.impairments`).

:class:`GoalDirectedUser` is what the person intends. It sees only what a person sees (the hand,
the object and its grasp region, the on-screen status, the mode indicator, the hand state). With
shared control it drives as the Automaton does; without it, it walks through the template's states
by hand, translating and rotating toward each via pose and pressing the hand button.
Like a person it slows down near its targets, corrects the grasp along the region's free axes
when the target drifts from the grasp it chose, and after a refusal moves the hand and retries
(up to :data:`RETRY_BUDGET` more refusals; then it gives up), or, when the fallback offers a
suggestion, accepts it (``guide``) and pushes on while the guidance takes it there. Its memory
(:class:`UserMemory`) records what the study measures: mode switches, the time spent switching,
the time it used the free axes, the refusals it saw, whether it gave up.
How it drives in each condition: docs/design-notes.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from sct_drake.control.hand import HAND_CLOSED, HAND_OPEN
from sct_drake.scene.plant import SceneHandles
from sct_drake.systems.automaton import APPROACH_GAIN
from sct_drake.systems.impairments import LEVELS, NONE, PERIOD_S, ImpairedInput, Impairment
from sct_drake.systems.joystick import MODE_SWITCH_BUTTON, NUM_BUTTONS, ROTATION, TRANSLATION
from sct_drake.systems.planner import Planner
from sct_drake.systems.scratch import declare_scratch

#: Without shared control: switch to rotation only within this distance of the via pose (m).
COARSE_M = 0.03
#: A via pose counts as reached within this fraction of the template's transition tolerances.
TOLERANCE_FRACTION = 0.5
#: Smallest deliberate deflection toward a via pose (the joystick's dead zone is 0.1: below it
#: nothing moves), and the rotation gain (deflection per rad; saturates at 0.5 rad).
MIN_DEFLECTION = 0.25
ROTATION_GAIN = 2.0
#: A mode-switch press is held this long (s); the user looks again after LOOK_S + its delay.
PRESS_S = 0.1
LOOK_S = 0.5
#: Refusals after the first that the user retries (then it gives up).
RETRY_BUDGET = 2
#: After a refusal the user moves the hand to the entry's approach line, this far before the entry,
#: with the entry's orientation, and tries again there.
RETRY_PULL_BACK_M = 0.08
#: In active mode: progress deflection per metre (or per rad) to the target, from MIN_DEFLECTION to 1
#: (slows down near the target), and free-axis deflection per unit of the free row's error.
ACTIVE_GAIN = 8.0
FREE_GAIN = 5.0
#: Smallest free-row error (m or rad) the user corrects.
FREE_DEAD_BAND = 0.01
#: How often (s) the user compares the target's grasp with the one it chose.
FREE_LOOK_S = 0.1


@dataclass(frozen=True)
class UserMemory:
    """The user's memory: the template state it works on (no shared control), the via poses of
    the grasp it chose (frozen once the entry was reached; 4x4 matrices), its last mode press,
    and its record of the trial (module docstring)."""

    phase: int = 0
    poses: tuple = ()
    last_press: float = -np.inf
    refusals: int = 0  # refusals seen (the status's checks less its activations)
    retry_pose: tuple | None = None  # 4x4 of the pose it retries from (after a refusal)
    preferred_b: tuple | None = None  # the region coordinates of the grasp it chose at activation
    gave_up: bool = False
    last_mode: int | None = None
    mode_switches: int = 0  # control mode changes seen (intended or not)
    presses: int = 0  # intended mode presses
    switching_s: float = 0.0  # time spent waiting for / making a mode switch
    free_axis_s: float = 0.0  # active time with a free axis pushed
    guided: bool = False  # accepted a fallback suggestion
    free_axes: tuple = (0.0, 0.0)  # the free-axis deflection it holds (looked at every FREE_LOOK_S)
    free_look: float = -np.inf
    wrong_since: float | None = None  # when it saw that the control mode is not the one it wants


@dataclass(frozen=True)
class UserModel:
    """A simulated user: an impairment (a level's name or an :class:`Impairment`) and a seed."""

    impairment: Impairment = field(default_factory=lambda: NONE)
    seed: int = 0

    @staticmethod
    def of(level: str | Impairment, seed: int = 0) -> "UserModel":
        if isinstance(level, str):
            if level not in LEVELS:
                raise ValueError(f"unknown impairment '{level}' (levels: {', '.join(LEVELS)})")
            level = LEVELS[level]
        return UserModel(level, int(seed))


def _rotation_vector(R_target, R) -> np.ndarray:
    """World-frame rotation vector that turns ``R`` into ``R_target`` (angle * axis)."""
    angle_axis = (R_target @ R.inverse()).ToAngleAxis()
    return angle_axis.angle() * angle_axis.axis()


def _toward(error: np.ndarray, gain: float) -> np.ndarray:
    """A deflection along ``error``: ``gain * |error|`` clipped to [MIN_DEFLECTION, 1]."""
    norm = float(np.linalg.norm(error))
    if norm < 1e-12:
        return np.zeros(3)
    return error / norm * float(np.clip(gain * norm, MIN_DEFLECTION, 1.0))


class GoalDirectedUser(LeafSystem):
    """The intended joystick command of a person completing ``task_id`` (docs/design-notes.md).

    ``shared_control``: False for the no-shared-control condition (the template's states by hand).

    .. pydrake_system::

        name: GoalDirectedUser
        input_ports:
        - status
        - plant_state
        - control_mode
        - hand_state
        output_ports:
        - axes
        - buttons
        - hand
        - guide
    """

    def __init__(self, planner: Planner, handles: SceneHandles, task_id: str, *, shared_control: bool = True, wait_s: float = LOOK_S):
        super().__init__()
        self._planner, self._task_id, self.shared_control, self.wait_s = planner, task_id, bool(shared_control), float(wait_s)
        plant = handles.plant
        self._plant, self._frame, self._nq = plant, handles.end_effector_frame, plant.num_positions()
        self._plant_scratch = declare_scratch(self, "plant scratch", plant.CreateDefaultContext)  # FK of the measured state
        self._status = self.DeclareAbstractInputPort("status", AbstractValue.Make({}))
        self._state = self.DeclareVectorInputPort("plant_state", plant.num_positions() + plant.num_velocities())
        self._mode = self.DeclareVectorInputPort("control_mode", 1)
        self._hand = self.DeclareVectorInputPort("hand_state", 1)
        self._index = self.DeclareAbstractState(AbstractValue.Make(UserMemory()))
        self._last_seen = None
        self.DeclareVectorOutputPort("axes", 3, self._calc_axes)
        self.DeclareVectorOutputPort("buttons", NUM_BUTTONS, self._calc_buttons)
        self.DeclareVectorOutputPort("hand", 1, self._calc_hand)
        self.DeclareVectorOutputPort("guide", 1, self._calc_guide)
        self.DeclarePeriodicUnrestrictedUpdateEvent(PERIOD_S, 0.0, self._update)

    def memory(self, context: Context) -> UserMemory:
        return context.get_abstract_state(self._index).get_value()

    def _pose(self, context: Context) -> tuple[np.ndarray, RigidTransform]:
        q = self._state.Eval(context)[: self._nq]
        q = np.where(np.isfinite(q), q, 0.0)
        plant_context = self._plant_scratch(context)
        self._plant.SetPositions(plant_context, q)
        return q, self._frame.CalcPoseInWorld(plant_context)

    def _seen(self, context: Context):
        """(q, EE pose, the task placed at the object) of the measured state; the last one is
        kept (a pure function of q: the outputs and the update of one step share it)."""
        q, X = self._pose(context)
        key = q.tobytes()
        if self._last_seen is None or self._last_seen[0] != key:
            self._last_seen = (key, q, X, self._planner.tasks_at(q)[self._task_id])
        return self._last_seen[1:]

    def _guidance_phase(self, status: dict) -> str | None:
        guidance = status.get("guidance") if status.get("mode") == "DEFAULT" else None
        return guidance.get("phase") if guidance and guidance.get("task") == self._task_id else None

    @staticmethod
    def _drive_to(target: RigidTransform, X: RigidTransform, template) -> tuple[np.ndarray, int, bool]:
        """(axes, mode, reached) toward a full pose by hand: translation first, rotation within COARSE_M."""
        position_error = target.translation() - X.translation()
        rotation_error = _rotation_vector(target.rotation(), X.rotation())
        position_ok = np.linalg.norm(position_error) <= TOLERANCE_FRACTION * template.position_tolerance
        rotation_ok = np.linalg.norm(rotation_error) <= TOLERANCE_FRACTION * template.rotation_tolerance
        if not rotation_ok and np.linalg.norm(position_error) <= COARSE_M:
            return _toward(rotation_error, ROTATION_GAIN), ROTATION, False
        axes = np.zeros(3) if position_ok else _toward(position_error, APPROACH_GAIN)
        return axes, TRANSLATION, bool(position_ok and rotation_ok)

    def _active_axes(self, status: dict, X: RigidTransform, task, memory: UserMemory) -> np.ndarray:
        """Active mode: the progress axis, slower near the state's target, and the free axes toward
        the grasp chosen at activation when the target has drifted from it."""
        axes = np.array([1.0, 0.0, 0.0])
        target = status.get("target")
        if not isinstance(target, RigidTransform):
            return axes
        distance = max(
            float(np.linalg.norm(target.translation() - X.translation())), float(np.linalg.norm(_rotation_vector(target.rotation(), X.rotation())))
        )
        axes[0] = float(np.clip(ACTIVE_GAIN * distance, MIN_DEFLECTION, 1.0))
        axes[1:3] = memory.free_axes
        return axes

    def intent(self, context: Context, memory: UserMemory) -> tuple[np.ndarray, int | None, float, bool]:
        """(axes, the control mode wanted or None, hand button, the current state reached)."""
        status = self._status.Eval(context)
        if self.shared_control:
            if memory.gave_up or status.get("completed"):
                return np.zeros(3), None, 0.0, False
            if status.get("mode") == "ACTIVE":
                q, X, task = self._seen(context)
                return self._active_axes(status, X, task, memory), None, 0.0, False
            if status.get("mode") != "DEFAULT":
                return np.zeros(3), None, 0.0, False
            phase = self._guidance_phase(status)
            if phase == "guiding":  # the guidance takes the hand to the suggestion while the user pushes
                return np.array([1.0, 0.0, 0.0]), None, 0.0, False
            if phase in ("searching", "offered"):
                return np.zeros(3), None, 0.0, False
            if status.get("reason") is None:
                q, X, task = self._seen(context)
                entry = task.tsr.poses(task.tsr.closest(X))[0]
                return np.clip(APPROACH_GAIN * (entry.translation() - X.translation()), -1.0, 1.0), TRANSLATION, 0.0, False
            if memory.retry_pose is None:  # refused: it looks, then moves the hand
                return np.zeros(3), None, 0.0, False
            q, X, task = self._seen(context)
            axes, mode, reached = self._drive_to(RigidTransform(np.asarray(memory.retry_pose)), X, task.template)
            return axes, mode, 0.0, reached
        q, X, task = self._seen(context)
        states = task.template.states
        if memory.phase >= len(states):
            return np.zeros(3), None, float(states[-1].hand == "closed"), False
        state = states[memory.phase]
        hand = float(state.hand == "closed")
        hand_state = float(self._hand.Eval(context)[0])
        if state.until == "hand_closed":
            return np.zeros(3), None, hand, hand_state == HAND_CLOSED
        if state.until == "hand_open":
            return np.zeros(3), None, hand, hand_state == HAND_OPEN
        poses = [RigidTransform(m) for m in memory.poses] if memory.poses else task.tsr.poses(task.tsr.closest(X))
        axes, mode, reached = self._drive_to(poses[state.to_via], X, task.template)
        return axes, mode, hand, reached

    def _wrong_mode(self, context: Context, wanted: int | None) -> bool:
        return wanted is not None and int(round(float(self._mode.Eval(context)[0]))) != wanted

    def _calc_axes(self, context: Context, output: BasicVector) -> None:
        axes, wanted, _, _ = self.intent(context, self.memory(context))
        output.SetFromVector(np.zeros(3) if self._wrong_mode(context, wanted) else axes)

    def _calc_buttons(self, context: Context, output: BasicVector) -> None:
        buttons = np.zeros(NUM_BUTTONS)
        buttons[MODE_SWITCH_BUTTON] = float(context.get_time() - self.memory(context).last_press < PRESS_S - 1e-9)
        output.SetFromVector(buttons)

    def _calc_hand(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector([self.intent(context, self.memory(context))[2]])

    def _calc_guide(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector([1.0 if self.shared_control and self._guidance_phase(self._status.Eval(context)) == "offered" else 0.0])

    def _retry_pose(self, context: Context, refusals: int) -> np.ndarray:
        """The pose it retries from: the nearest entry's, ``refusals`` x RETRY_PULL_BACK_M back along its approach."""
        q, X, task = self._seen(context)
        poses = task.tsr.poses(task.tsr.closest(X))
        approach = poses[1].translation() - poses[0].translation() if len(poses) > 1 else np.zeros(3)
        norm = float(np.linalg.norm(approach))
        approach = approach / norm if norm > 1e-9 else poses[0].rotation().matrix()[:, 2]
        return RigidTransform(poses[0].rotation(), poses[0].translation() - RETRY_PULL_BACK_M * max(refusals, 1) * approach).GetAsMatrix4()

    def _record(self, context: Context, memory: UserMemory, wanted: int | None) -> UserMemory:
        """The study's record: mode switches seen, time switching, free-axis time, refusals, giving up."""
        status = self._status.Eval(context)
        mode = int(round(float(self._mode.Eval(context)[0])))
        changes = {}
        if memory.last_mode is not None and mode != memory.last_mode:
            changes["mode_switches"] = memory.mode_switches + 1
        changes["last_mode"] = mode
        if self._wrong_mode(context, wanted):
            changes["switching_s"] = memory.switching_s + PERIOD_S
        if not self.shared_control:
            return replace(memory, **changes)
        if status.get("mode") == "ACTIVE":
            if memory.preferred_b is None:
                q, X, task = self._seen(context)
                changes["preferred_b"] = tuple(task.tsr.closest(X))
            target = status.get("target")
            preferred = changes.get("preferred_b", memory.preferred_b)
            if isinstance(target, RigidTransform) and context.get_time() - memory.free_look >= FREE_LOOK_S - 1e-9:
                q, X, task = self._seen(context)
                widths = task.tsr.bounds[:, 1] - task.tsr.bounds[:, 0]
                free = np.flatnonzero(widths > 1e-12)[:2]
                error = (np.asarray(preferred) - task.tsr.closest(target))[free]
                error = np.where(np.abs(error) < FREE_DEAD_BAND, 0.0, error)
                held = np.zeros(2)
                held[: len(free)] = np.clip(FREE_GAIN * error, -1.0, 1.0)
                changes.update(free_axes=tuple(float(v) for v in held), free_look=context.get_time())
            if np.any(np.abs(changes.get("free_axes", memory.free_axes)) > 0):
                changes["free_axis_s"] = memory.free_axis_s + PERIOD_S
            changes["retry_pose"] = None
        else:
            changes.update(free_axes=(0.0, 0.0), preferred_b=None)
        refusals = int(status.get("checks", 0)) - int(status.get("activations", 0))
        if refusals > memory.refusals:  # a new refusal: retry within the budget, else give up
            changes["refusals"] = refusals
            changes["retry_pose"] = None
            changes["gave_up"] = refusals > 1 + RETRY_BUDGET
        elif status.get("mode") == "DEFAULT" and status.get("reason") is not None and memory.retry_pose is None and not memory.gave_up:
            phase = self._guidance_phase(status)
            if phase is None or phase == "none":  # no suggestion (or no fallback): move the hand
                changes["retry_pose"] = tuple(map(tuple, self._retry_pose(context, memory.refusals)))
            elif phase in ("offered", "guiding"):
                changes["guided"] = True
        return replace(memory, **changes)

    def _update(self, context: Context, state) -> None:
        memory = self.memory(context)
        _, wanted, _, reached = self.intent(context, memory)
        now = context.get_time()
        if not self._wrong_mode(context, wanted):
            memory = replace(memory, wrong_since=None) if memory.wrong_since is not None else memory
        elif memory.wrong_since is None:  # it sees the mode is wrong: it looks before it presses
            memory = replace(memory, wrong_since=now)
        elif now - memory.wrong_since >= self.wait_s - 1e-9 and now - memory.last_press >= self.wait_s:
            memory = replace(memory, last_press=now, presses=memory.presses + 1)
        memory = self._record(context, memory, wanted)
        if reached and self.shared_control:  # at the retry pose and still refused: nothing left to try
            memory = replace(memory, gave_up=True)
        elif reached:
            poses = memory.poses
            if not poses:  # the entry reached: this grasp's via poses, frozen in the world
                q, X, task = self._seen(context)
                poses = tuple(X_via.GetAsMatrix4() for X_via in task.tsr.poses(task.tsr.closest(X)))
            memory = replace(memory, phase=memory.phase + 1, poses=poses)
        state.get_mutable_abstract_state(self._index).set_value(memory)


def add_user(
    builder,
    user: UserModel,
    planner: Planner,
    handles: SceneHandles,
    task_id: str,
    *,
    state_machine,
    joystick,
    hand,
    shared_control: bool = True,
    plant_state=None,
) -> ImpairedInput:
    """A :class:`GoalDirectedUser` and its :class:`ImpairedInput` in ``builder``, wired to the
    state machine's ``status``, the plant's state, the joystick's ``control_mode`` and the hand
    controller's ``hand_state``; without ``shared_control`` the user's hand button drives the hand
    controller's ``hand_command``. ``plant_state``: the port of the scene's state (default the
    plant's). Returns the ImpairedInput: its ``axes`` and ``buttons`` are the joystick source's."""
    intent = builder.AddNamedSystem(
        "user", GoalDirectedUser(planner, handles, task_id, shared_control=shared_control, wait_s=LOOK_S + user.impairment.delay_s)
    )
    impaired = builder.AddNamedSystem("impaired_input", ImpairedInput(user.impairment, user.seed))
    builder.Connect(state_machine.GetOutputPort("status"), intent.GetInputPort("status"))
    builder.Connect(plant_state or handles.plant.get_state_output_port(), intent.GetInputPort("plant_state"))
    builder.Connect(joystick.GetOutputPort("control_mode"), intent.GetInputPort("control_mode"))
    builder.Connect(hand.GetOutputPort("hand_state"), intent.GetInputPort("hand_state"))
    for name in ("axes", "buttons", "hand"):
        builder.Connect(intent.GetOutputPort(name), impaired.GetInputPort(f"intended_{name}"))
    if not shared_control:
        builder.Connect(impaired.GetOutputPort("hand"), hand.GetInputPort("hand_command"))
    else:  # accepting a suggestion is a deliberate press (the fallback's guide button)
        builder.Connect(intent.GetOutputPort("guide"), state_machine.GetInputPort("guide"))
    return impaired
