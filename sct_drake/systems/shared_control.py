"""The SCT state machine: default mode, feasibility-checked activation, active constraints.

Paper sec. III and V: in the default mode the joystick twist is integrated into the commanded EE
pose; within a task's activation distance the planner runs A1-A2 (and B3-B5); a feasible task
activates its refined SCT, whose states the three axes drive along their active constraints, with
transitions on reaching via points or on hand closure, and abort back to default mode. Active tasks
are re-checked as the scene changes (``sct_drake.systems.recheck``); a refusal may start the
fallback guidance (``sct_drake.systems.guidance``). All run-time state is one abstract state value,
:class:`MachineState`. Entry point: :class:`SharedControlStateMachine`; details in docs/design-notes.md.
"""

from __future__ import annotations

import time
from collections import Counter

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from sct_drake.control.faults import AXIS_SLACK, BUTTONS_INVALID, COMMAND_NONFINITE, STATE_NONFINITE, all_finite, checked_axes
from sct_drake.control.hand import HAND_CLOSED, HAND_MOVING, HAND_OPEN
from sct_drake.geometry.so3 import rotation_angle
from sct_drake.scene.plant import SceneHandles
from sct_drake.scene.settings import SpeedLimits, StateMachineSettings
from sct_drake.systems.activation import ActivationPolicy, record_update_time, update_time_summary
from sct_drake.systems.guidance import Guidance, guide_pressed
from sct_drake.systems.machine_state import MachineState, Mode, after_walls_verdict, refusals_with, refused_here, replace
from sct_drake.systems.planner import Planner
from sct_drake.systems.recheck import Rechecker
from sct_drake.systems.scratch import declare_scratch


def integrate_twist(X: RigidTransform, twist: np.ndarray, dt: float) -> RigidTransform:
    """The pose after applying a world-frame twist (angular about the EE origin, then linear) for dt."""
    angle = float(np.linalg.norm(twist[:3])) * dt
    R = X.rotation()
    if angle > 0:
        axis = twist[:3] / np.linalg.norm(twist[:3])
        from pydrake.common.eigen_geometry import AngleAxis

        R = RotationMatrix(AngleAxis(angle, axis)) @ R
    return RigidTransform(R, X.translation() + twist[3:] * dt)


class SharedControlStateMachine(LeafSystem):
    """The SCT finite state machine (sec. III) with feasibility checks before activation (sec. V).

    .. pydrake_system::

        name: SharedControlStateMachine
        input_ports:
        - joystick_axes
        - joystick_twist
        - abort
        - plant_state
        - hand_state
        - guide
        output_ports:
        - commanded_pose
        - hand_command
        - mode
        - reason
        - status
        - plans
        - faults
    """

    def __init__(
        self,
        planner: Planner,
        handles: SceneHandles,
        *,
        initial_pose: RigidTransform = RigidTransform(),
        activation: str = "checked",
        settings: StateMachineSettings | None = None,
        speeds: SpeedLimits | None = None,
        worker_planner: Planner | None = None,
        recheck_planner: Planner | None = None,
        guidance: bool = False,
        walls=None,
    ):
        """``handles``: the plant whose state arrives on ``plant_state`` (its kinematics only: a
        scratch context of it is made here). ``settings`` and ``speeds`` default to the scenario's
        ``control.state_machine`` and ``control.speeds``; ``settings.refinement`` chooses how the
        refined region reaches an activated SCT (``sct_drake.systems.activation``); the
        ``background`` policy refines on ``worker_planner``, a planner with a model of its own, and
        re-checks (``settings.recheck``, with checked activation only) on ``recheck_planner``;
        ``guidance``: on a refusal, the fallback search and the guidance to its suggestion (checked
        activation only; the planners need ``suggest``). ``walls``: a
        :class:`~sct_drake.planning.walls.WallGuard` that judges every new command outside a task
        (None: the virtual walls are off)."""
        super().__init__()
        if activation not in ("checked", "always", "off"):  # off: no shared control, default mode only
            raise ValueError(f"activation must be 'checked', 'always' or 'off', got '{activation}'")
        self.planner = planner
        self.activation = activation
        control = handles.scenario.control
        self.settings = settings or control.state_machine
        speeds = speeds or control.speeds
        self.period = self.settings.period
        self._activation = ActivationPolicy(
            planner, self.settings.refinement, delay_s=self.settings.refinement_delay_s, worker_planner=worker_planner
        )
        self._rechecker = (
            Rechecker(planner, self.settings, worker_planner=recheck_planner) if (self.settings.recheck and activation == "checked") else None
        )
        self._guidance = (
            Guidance(self._activation, period=self.period, max_linear_speed=speeds.max_linear_speed, max_angular_speed=speeds.max_angular_speed)
            if guidance and activation == "checked"
            else None
        )
        self.max_linear_speed = speeds.max_linear_speed
        self.max_angular_speed = speeds.max_angular_speed
        # The largest twist the Joystick commands (its full deflection); beyond is a bad sample.
        self._twist_limits = np.array([self.max_angular_speed] * 3 + [self.max_linear_speed] * 3) * (1.0 + AXIS_SLACK)
        self._plant = handles.plant
        # FK of the measured state: a scratch plant context per Context of this system, not the planner's.
        self._plant_scratch = declare_scratch(self, "plant scratch", self._plant.CreateDefaultContext)
        self._handles = handles
        self._nq = self._plant.num_positions()
        self._axes_port = self.DeclareVectorInputPort("joystick_axes", 3)
        self._twist_port = self.DeclareVectorInputPort("joystick_twist", 6)
        self._abort_port = self.DeclareVectorInputPort("abort", 1)
        self._state_port = self.DeclareVectorInputPort("plant_state", self._plant.num_positions() + self._plant.num_velocities())
        self._hand_port = self.DeclareVectorInputPort("hand_state", 1)
        self._guide_port = self.DeclareVectorInputPort("guide", 1)  # not connected: not pressed
        self._index = self.DeclareAbstractState(AbstractValue.Make(MachineState(X_command=RigidTransform(initial_pose))))
        ticket = {self.abstract_state_ticket(self._index)}
        self.DeclareAbstractOutputPort("commanded_pose", lambda: AbstractValue.Make(RigidTransform()), self._calc_pose, prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("hand_command", 1, self._calc_hand, prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("mode", 1, self._calc_mode, prerequisites_of_calc=ticket)
        self.DeclareAbstractOutputPort("reason", lambda: AbstractValue.Make(None), self._calc_reason, prerequisites_of_calc=ticket)
        self.DeclareAbstractOutputPort("status", lambda: AbstractValue.Make({}), self._calc_status, prerequisites_of_calc=ticket)
        self.DeclareAbstractOutputPort("plans", lambda: AbstractValue.Make(()), self._calc_plans, prerequisites_of_calc=ticket)
        self.DeclareAbstractOutputPort("faults", lambda: AbstractValue.Make({}), self._calc_faults, prerequisites_of_calc=ticket)
        self._walls = walls
        if walls is not None:  # the guard's scratch context, one per Context of this system
            self._walls_scratch = declare_scratch(self, "virtual walls scratch", walls.new_scratch)
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.period, 0.0, self._update)

    # -- state access ---------------------------------------------------------------------------
    def machine_state(self, context: Context) -> MachineState:
        return context.get_abstract_state(self._index).get_value()

    def set_machine_state(self, context: Context, state: MachineState) -> None:
        context.get_mutable_abstract_state(self._index).set_value(state)

    def set_command(self, context: Context, X: RigidTransform) -> None:
        self.set_machine_state(context, replace(self.machine_state(context), X_command=RigidTransform(X)))

    def active_state(self, state: MachineState):
        """The instantiated SCT state (``ActiveState``) the machine is in, or None."""
        if state.mode is not Mode.ACTIVE:
            return None
        return state.sct.states[state.state_index]

    # -- outputs --------------------------------------------------------------------------------
    def _calc_pose(self, context, output) -> None:
        output.set_value(self.machine_state(context).X_command)

    def _calc_hand(self, context, output: BasicVector) -> None:
        output.SetFromVector([1.0 if self.machine_state(context).hand_closed else 0.0])

    def _calc_mode(self, context, output: BasicVector) -> None:
        output.SetFromVector([self.machine_state(context).mode.value])

    def _calc_reason(self, context, output) -> None:
        output.set_value(self.machine_state(context).reason)

    def _calc_plans(self, context, output) -> None:
        output.set_value(self.machine_state(context).plans)

    def _calc_faults(self, context, output) -> None:
        output.set_value(dict(self.machine_state(context).faults))

    def plans(self, context: Context) -> tuple:
        """Every plan result of the run in ``context`` (the ``plans`` port's value)."""
        return self.machine_state(context).plans

    def _calc_status(self, context, output) -> None:
        state = self.machine_state(context)
        status = {
            "mode": state.mode.name,
            "activations": state.activations,
            "checks": len(state.plans),
            "completed": state.completed,
            "visited": list(state.visited),
            "reason": state.reason,
            "sct_state": None,
            "task": None,
            "target": None,
            "progress": state.progress,
        }
        active = self.active_state(state)
        if active is not None:
            sct = state.sct
            status.update(sct_state=active.name, task=sct.task.object_id, target=self._target(sct, state))
        status.update(
            activation_latency_s=state.activation_latency_s,
            refinement_ready_s=state.refinement_ready_s,
            refinement_pending=state.pending is not None,
            update_ms=update_time_summary(state.update_histogram, state.update_max_ms),
            paused=state.recheck.paused,
            rechecks=state.recheck.summary(context.get_time()) if self._rechecker else None,
            guidance=state.guidance.summary() if state.guidance else None,
            suggestion=state.guidance.suggestion.to_json() if state.guidance and state.guidance.suggestion else None,
            walls=state.walls.summary() if self._walls is not None else None,
        )
        output.set_value(status)

    # -- the machine ----------------------------------------------------------------------------
    def _measured(self, context: Context) -> tuple[np.ndarray, RigidTransform]:
        x = self._state_port.Eval(context)
        q = x[: self._nq].copy()
        plant_context = self._plant_scratch(context)
        self._plant.SetPositions(plant_context, q)
        return q, self._handles.end_effector_frame.CalcPoseInWorld(plant_context)

    def _scene_positions(self, context: Context) -> np.ndarray:
        """Object and obstacle origins in the scratch plant context (set by :meth:`_measured` in the same update)."""
        plant_context = self._plant_scratch(context)
        positions = [frame.CalcPoseInWorld(plant_context).translation() for frame in self._handles.model_frames.values()]
        return np.array(positions).reshape(-1, 3)

    def _target(self, sct, state: MachineState) -> RigidTransform:
        active = sct.states[state.state_index]
        if active.template.constraint == "guidance":
            return active.constraint.X_goal
        return sct.tsr.poses(np.array(state.b))[active.template.to_via]

    def _command_for(self, sct, state: MachineState) -> RigidTransform:
        active = sct.states[state.state_index]
        if active.template.constraint == "guidance":
            return active.constraint.pose_at(state.progress)
        return active.constraint.pose_at(np.array(state.b), state.progress)

    def _checked_inputs(self, context: Context) -> tuple[np.ndarray, np.ndarray, bool, float, list]:
        """(axes, twist, abort pressed, hand state, fault kinds) with bad samples as no command."""
        faults = []
        axes, twist = self._axes_port.Eval(context), self._twist_port.Eval(context)
        if checked_axes(axes)[1] is not None or not all_finite(twist) or (np.abs(twist) > self._twist_limits).any():
            axes, twist = np.zeros(3), np.zeros(6)
            faults.append(COMMAND_NONFINITE)
        abort = float(self._abort_port.Eval(context)[0])
        hand = float(self._hand_port.Eval(context)[0])
        if not np.isfinite(abort):
            abort = 0.0
            faults.append(BUTTONS_INVALID)
        if hand not in (HAND_MOVING, HAND_OPEN, HAND_CLOSED):
            hand = HAND_MOVING
            faults.append(STATE_NONFINITE)
        return axes, twist, abort >= 0.5, hand, faults

    def _update(self, context: Context, full_state) -> None:
        start = time.perf_counter()
        state = self._step(context, self.machine_state(context))
        histogram, max_ms = record_update_time(state.update_histogram, state.update_max_ms, (time.perf_counter() - start) * 1e3)
        full_state.get_mutable_abstract_state(self._index).set_value(replace(state, update_histogram=histogram, update_max_ms=max_ms))

    def _swap_in_refinement(self, state: MachineState, now: float) -> MachineState:
        """The refined region in force once it is ready (continuous: ``b`` is in both regions)."""
        if state.pending is None:
            return state
        if state.mode is not Mode.ACTIVE:
            return replace(state, pending=None)  # the task ended first
        ready = self._activation.ready(state.pending, now)
        if ready is None:
            return state
        refined, after = ready
        if refined is None:
            return replace(state, pending=None, refinement_ready_s=None)
        return replace(state, sct=refined.sct, plans=state.plans[:-1] + (refined,), pending=None, refinement_ready_s=after)

    def _step(self, context: Context, state: MachineState) -> MachineState:
        state = self._swap_in_refinement(state, context.get_time())
        axes, twist, abort, hand, faults = self._checked_inputs(context)
        if not all_finite(self._state_port.Eval(context)):
            faults.append(STATE_NONFINITE)
            return self._with_faults(state, faults)
        q, X_measured = self._measured(context)
        now, rechecker = context.get_time(), self._rechecker
        if state.mode is Mode.ACTIVE and abort:
            # Remembered like a refusal: not offered again until the EE moved or the scene changed.
            task_id = state.sct.task.object_id
            state = replace(
                state,
                mode=Mode.DEFAULT,
                visited=state.visited + ("aborted",),
                refused=refusals_with(state, task_id, X_measured, self._scene_positions(context)),
            )
            state = replace(state, recheck=rechecker.ended(now, state.recheck)) if rechecker else state
        elif state.mode is Mode.DEFAULT:
            X_before = state.X_command
            guide, plans_before, guided = guide_pressed(self._guide_port, context, faults), len(state.plans), False
            if self._guidance:
                state, guided = self._guidance.before_check(state, axes=axes, guide=guide, abort=abort, X_measured=X_measured, now=now)
            state = self._default_step(context, np.zeros(6) if guided else twist, state, q, X_measured, now)
            if self._guidance:
                state = self._guidance.after_check(state, plans_before, q, now, activated=state.mode is Mode.ACTIVE, tasks_at=self.planner.tasks_at)
            if self._walls is not None and state.mode is Mode.DEFAULT:
                state = self._walls_step(context, state, q, X_measured, X_before)
            elif state.walls.holding or state.walls.posture is not None:  # a task took over: its own posture
                state = replace(state, walls=replace(state.walls, holding=False, stopped=False, posture=None))
            if state.mode is Mode.ACTIVE and rechecker:
                state = replace(
                    state, recheck=rechecker.started(now, rechecker.watched(self._plant_scratch(context), self._handles, state), state.recheck)
                )
        else:
            if rechecker:  # the verdicts in force, a re-check asked when due; never waits
                state = rechecker.step(
                    state,
                    now=now,
                    q_full=q,
                    v_full=self._state_port.Eval(context)[self._nq :],
                    positions=rechecker.watched(self._plant_scratch(context), self._handles, state),
                )
            if state.recheck.paused is None:  # paused: the commanded pose holds, no transition fires
                state = self._active_step(axes, hand, state, X_measured)
            if state.mode is Mode.DEFAULT and rechecker:
                state = replace(state, recheck=rechecker.ended(now, state.recheck))
        return self._with_faults(state, faults)

    def _walls_step(self, context: Context, state: MachineState, q: np.ndarray, X_measured: RigidTransform, X_before: RigidTransform) -> MachineState:
        """The new command outside a task, unless it would take a robot body into the virtual walls
        or the wheelchair, or lead the arm by more than the leash: then the previous command holds
        (``sct_drake.planning.walls``)."""
        scratch = self._walls_scratch(context)
        v = self._state_port.Eval(context)[self._nq :]
        verdict = self._walls.judge(scratch, q, v, X_measured, X_before, state.X_command, self.period)
        arm = self._handles.arm_position_indices
        return after_walls_verdict(
            state, verdict, q_arm=q[arm], X_measured=X_measured, X_before=X_before, period=self.period, near=lambda: self._walls.near(scratch, q)
        )

    @staticmethod
    def _with_faults(state: MachineState, faults: list) -> MachineState:
        if not faults:
            return state
        return replace(state, faults=tuple(sorted((Counter(dict(state.faults)) + Counter(faults)).items())))

    def _default_step(
        self, context: Context, twist: np.ndarray, state: MachineState, q: np.ndarray, X_measured: RigidTransform, now: float
    ) -> MachineState:
        X_command = integrate_twist(state.X_command, twist, self.period)
        state = replace(state, X_command=X_command)
        objects = self._scene_positions(context)
        for task_id, task in (self.planner.tasks_at(q) if self.activation != "off" else {}).items():
            if task_id in state.done_tasks:
                continue
            if task.tsr.distance(X_measured) > task.template.activation_distance:
                continue
            if Guidance.holds(state.guidance, task_id) or refused_here(  # on its way to a suggestion: checked on arrival
                state, task_id, X_measured, objects, retry_distance_m=self.settings.retry_distance_m, move_m=self.settings.recheck_move_m
            ):
                continue
            pending = None
            if self.activation == "always":  # ground truth of the evaluation: A1-A2 only predicts
                started = time.perf_counter()
                result = self.planner.plan(task_id, q, refine_region=False, instantiate_infeasible=True)
                latency = time.perf_counter() - started
            else:
                result, pending, latency = self._activation.activate(task_id, q, now)
            refined_now = result.sct is not None and pending is None and self.activation != "always"
            state = replace(state, plans=state.plans + (result,), activation_latency_s=latency, refinement_ready_s=0.0 if refined_now else None)
            summary = result.to_json()
            if result.sct is None:
                return replace(
                    state,
                    reason=summary["reason"] | {"task": task_id, "failed_step": summary["failed_step"]},
                    refused=refusals_with(state, task_id, X_measured, objects),
                )
            first = result.sct.states[0]
            activated = replace(
                state,
                mode=Mode.ACTIVE,
                sct=result.sct,
                pending=pending,
                state_index=0,
                b=tuple(result.sct.b_entry),
                progress=0.0,
                reason=None,
                activations=state.activations + 1,
                visited=state.visited + (first.name,),
                hand_closed=first.template.hand == "closed",
            )
            return replace(activated, X_command=self._command_for(result.sct, activated))
        return state

    def _active_step(self, axes: np.ndarray, hand: float, state: MachineState, X_measured: RigidTransform) -> MachineState:
        sct = state.sct
        active = sct.states[state.state_index]
        # Axis 0: progress toward the target via point, at the user's speed.
        if active.template.constraint == "guidance":
            X_start, X_goal = active.constraint.X_start, active.constraint.X_goal
            length = max(
                float(np.linalg.norm(X_goal.translation() - X_start.translation())) / self.max_linear_speed,
                rotation_angle(X_start.rotation(), X_goal.rotation()) / self.max_angular_speed,
            )
        else:
            length = active.constraint.length / self.max_linear_speed
        progress = 1.0 if length <= 1e-9 else min(max(state.progress + axes[0] * self.period / length, 0.0), 1.0)
        b = np.array(state.b)
        if active.template.constraint == "region":
            widths = sct.tsr.bounds[:, 1] - sct.tsr.bounds[:, 0]
            free = np.flatnonzero(widths > 0)
            speeds = np.where(free < 3, self.settings.free_row_position_speed, self.settings.free_row_angle_speed)
            for axis, row, speed in zip(axes[1:3], free[:2], speeds[:2]):
                b[row] += axis * speed * self.period
            b = sct.tsr.clip(b)
        state = replace(state, progress=progress, b=tuple(b), hand_closed=active.template.hand == "closed")
        # The command is built in the state's task coordinates, so it satisfies the active
        # constraint by construction (the projection of sec. IV-C would return it unchanged).
        state = replace(state, X_command=self._command_for(sct, state))
        if not self._transition_fired(sct, state, X_measured, hand):
            return state
        if state.state_index + 1 == len(sct.states):
            return replace(
                state,
                mode=Mode.DEFAULT,
                completed=state.completed + 1,
                visited=state.visited + ("completed",),
                done_tasks=state.done_tasks + (sct.task.object_id,),
            )
        following = replace(state, state_index=state.state_index + 1, progress=0.0)
        following = replace(
            following,
            visited=state.visited + (sct.states[following.state_index].name,),
            hand_closed=sct.states[following.state_index].template.hand == "closed",
        )
        return replace(following, X_command=self._command_for(sct, following))

    def _transition_fired(self, sct, state: MachineState, X_measured: RigidTransform, hand: float) -> bool:
        template = sct.states[state.state_index].template
        if template.until == "hand_closed":
            return hand == HAND_CLOSED
        if template.until == "hand_open":
            return hand == HAND_OPEN
        if state.progress < 1.0:
            return False
        target = self._target(sct, state)
        position_error = float(np.linalg.norm(target.translation() - X_measured.translation()))
        rotation_error = rotation_angle(target.rotation(), X_measured.rotation())
        return sct.task.tolerances.at_goal(position_error, rotation_error)
