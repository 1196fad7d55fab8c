"""Gains, speeds and tolerances as data: one dataclass each, read from the scenario.

A scenario may set any of them in its ``control`` block (:class:`ControlSettings`); what it leaves
out keeps the default below. Every runtime system and the planner read the same objects, so the
planner's model of the controller cannot drift from the controller: :class:`Tolerances`,
:class:`SpeedLimits`, :class:`ImpedanceGains`, :class:`HandGains`, :class:`StateMachineSettings`.
Stiffness and damping left ``None`` are derived from the robot (``sct_drake.control.gains``).
"""

import math
from dataclasses import dataclass, field, fields

from sct_drake.errors import SctDrakeError
from sct_drake.geometry.speeds import SpeedLimits  # the interpolator's own; a scenario's control.speeds

#: The clearance (m) the planner's inverse kinematics keeps between every pair of bodies it checks
#: (``sct_drake.planning.ik``); a robot link pair nearer than this by design blocks every solve
#: unless it is filtered (``sct_drake.scene.arm_cut.overlapping_pairs``).
PLANNER_CLEARANCE_M = 0.005


@dataclass
class Tolerances:
    """Pose tolerances (m, rad).

    Fields:
        converged_position_m, converged_rotation_rad: the connect step's IK iterates on a waypoint
            until it tracks it this well.
        transition_position_m, transition_rotation_rad: an SCT transition fires when the EE is this
            close to the state's target via point (paper sec. VI-A: 0.02 m, 0.15 rad); a planned path
            fails when its error at a via point stays above them.
        path_deviation_m, path_deviation_rad: a planned path fails when its EE is farther than this
            off the path on the way (the impedance controller lags a path it cannot follow exactly
            and still reaches the via point).
    """

    converged_position_m: float = 0.001
    converged_rotation_rad: float = 0.01
    transition_position_m: float = 0.02
    transition_rotation_rad: float = 0.15
    path_deviation_m: float = 0.05
    path_deviation_rad: float = 0.3

    def at_goal(self, position_error: float, rotation_error: float) -> bool:
        """Whether a pose this far from a via point satisfies the transition tolerance."""
        return position_error <= self.transition_position_m and rotation_error <= self.transition_rotation_rad

    def on_path(self, position_error: float, rotation_error: float) -> bool:
        """Whether a pose this far from its waypoint on the way is within the path deviation."""
        return position_error <= self.path_deviation_m and rotation_error <= self.path_deviation_rad

    def converged(self, position_error: float, rotation_error: float) -> bool:
        """Whether the IK has converged on a waypoint (strictly below the convergence pair)."""
        return position_error < self.converged_position_m and rotation_error < self.converged_rotation_rad


@dataclass
class ImpedanceGains:
    """The Cartesian impedance controller (see ``sct_drake.control.impedance``).

    Fields:
        translational_stiffness (N/m), rotational_stiffness (Nm/rad), damping_ratio: the
            Cartesian spring-damper at the EE.
        null_space_stiffness (Nm/rad), null_space_damping (Nm s/rad): the posture task.
        joint_damping (Nm s/rad): on every arm joint, on top of the Cartesian damping.
        The five stiffness and damping fields: ``None`` (the default) derives them from the robot
        (``sct_drake.control.gains.impedance_gains_for``; 803 N/m, 40 Nm/rad, 8 Nm/rad,
        2 Nm s/rad and 1 Nm s/rad on the EDAN-like arm).
        period (s): the controller is digital, torques computed every period and held.
        max_discrete_damping: largest ``period * lambda_max(M^-1 B)`` of the velocity feedback
            before it is scaled down (explicit damping held one period is stable below 2).
        model_period (s): opt-in multi-rate law. ``None`` (the default): the whole law every
            ``period``. A multiple of ``period``: the terms that need the mass matrix (the
            null-space projector, the Cartesian damping and its rate scaling) are recomputed at
            this period and held in between, while the EE pose, the Jacobian, gravity and the
            feedback are evaluated every ``period`` (docs/design-notes.md).
    """

    translational_stiffness: float | None = None
    rotational_stiffness: float | None = None
    damping_ratio: float = 0.9
    null_space_stiffness: float | None = None
    null_space_damping: float | None = None
    joint_damping: float | None = None
    period: float = 0.004
    max_discrete_damping: float = 1.0
    model_period: float | None = None


@dataclass
class HandGains:
    """The hand's finger PD and its "settled" test (see ``sct_drake.control.hand``).

    Units follow the finger joints: rad for revolute fingers, m for prismatic ones (then the
    stiffness is in N/m, the damping in N s/m, the speed in m/s).

    Fields:
        finger_stiffness (Nm/rad or N/m), finger_damping (Nm s/rad or N s/m): the PD toward open
            or closed; its torque (force) is limited by the scenario's ``robot.hand_squeeze``.
        control_period (s): the PD is digital, computed every period and held.
        settled_speed (rad/s or m/s), at_target_rad (rad or m), settle_time (s), period (s): the
            hand is settled when every finger moves slower than ``settled_speed`` or sits within
            ``at_target_rad`` of its target for ``settle_time``, checked every ``period``.
        The four fields of the PD and the settle test (not the times): ``None`` (the default)
        derives them per finger from the hand (``sct_drake.control.gains.finger_gains_for``;
        6 Nm/rad, 0.15 Nm s/rad, 0.05 rad/s and 0.02 rad on the EDAN-like hand).
    """

    finger_stiffness: float | None = None
    finger_damping: float | None = None
    control_period: float = 0.004
    settled_speed: float | None = None
    at_target_rad: float | None = None
    settle_time: float = 0.3
    period: float = 0.01


@dataclass
class StateMachineSettings:
    """The SCT state machine.

    Fields:
        period (s): its periodic update.
        retry_distance_m: after a refusal, the task is asked again only when the EE has moved this
            far or an object has moved.
        free_row_position_speed (m/s), free_row_angle_speed (rad/s): the free TSR rows at full
            deflection in active mode.
        refinement: how the refined region reaches an activated SCT (``sct_drake.systems.activation``):
            ``synchronous`` (B3-B5 inside the activation), ``deferred`` (activated at once on the
            path of A1-A2, the refined region in force ``refinement_delay_s`` of simulated time
            later: deterministic; the default) or ``background`` (a worker thread; teleop).
        refinement_delay_s (s): the ``deferred`` policy's delay, about what B3-B4 take.
        recheck: re-check an active task while the scene changes (``sct_drake.systems.recheck``):
            A1-A2 again for the states to come whenever an object or obstacle moved
            ``recheck_move_m`` and, if ``recheck_periodic`` (default: when the scene has obstacles,
            which move by themselves) or while paused, every ``recheck_period_s``; a failing re-check pauses the SCT (the commanded
            pose holds) until one passes. Only with checked activation (never in the evaluation's
            ground truth, which activates every task). ``simulate --no-recheck`` turns it off.
        recheck_delay_s (s): with the ``deferred`` refinement policy, a re-check's verdict comes
            into force this much simulated time after it was asked (deterministic; about what
            it takes); with ``background`` it runs in a worker thread and takes the wall time it takes.
        recheck_horizon_s (s), recheck_margin_m (m): moving obstacles are kept this clearance from
            the remaining path where they are and where they will be within the horizon.
        guidance: on a refusal, search for a pose nearby from which the task is feasible and
            guide the EE there when the user presses ``guide`` (``sct_drake.systems.guidance``; the
            searches run by the refinement policy). Off by default; teleop and the demo's
            guided story turn it on.
    """

    period: float = 0.02
    retry_distance_m: float = 0.05
    free_row_position_speed: float = 0.05
    free_row_angle_speed: float = 0.3
    refinement: str = "deferred"
    refinement_delay_s: float = 0.1
    recheck: bool = True
    recheck_period_s: float = 0.2
    recheck_periodic: bool | None = None
    recheck_move_m: float = 0.01
    recheck_delay_s: float = 0.05
    recheck_horizon_s: float = 1.0
    recheck_margin_m: float = 0.02
    guidance: bool = False


@dataclass
class SupervisorSettings:
    """The supervisor between the controller and an LCM driver (``sct_drake.systems.supervisor``).

    Fields:
        max_tcp_speed (m/s): the tool centre point faster than this holds the arm (an assistive arm
            near a person; the interpolator commands at most ``speeds.max_linear_speed``).
    """

    max_tcp_speed: float = 0.25


@dataclass
class ControlSettings:
    """The scenario's ``control`` block; every part optional, defaults as documented in each class.

    Fields: ``impedance`` (:class:`ImpedanceGains`), ``hand`` (:class:`HandGains`),
    ``state_machine`` (:class:`StateMachineSettings`), ``speeds`` (:class:`SpeedLimits`),
    ``tolerances`` (:class:`Tolerances`; a task template's transition tolerance overrides its
    transition pair for that task), ``supervisor`` (:class:`SupervisorSettings`).
    """

    impedance: ImpedanceGains = field(default_factory=ImpedanceGains)
    hand: HandGains = field(default_factory=HandGains)
    state_machine: StateMachineSettings = field(default_factory=StateMachineSettings)
    speeds: SpeedLimits = field(default_factory=SpeedLimits)
    tolerances: Tolerances = field(default_factory=Tolerances)
    supervisor: SupervisorSettings = field(default_factory=SupervisorSettings)


#: Fields that may be zero (the others must be positive).
_MAY_BE_ZERO = {
    "null_space_stiffness",
    "null_space_damping",
    "joint_damping",
    "finger_damping",
    "at_target_rad",
    "settled_speed",
    "settle_time",
    "retry_distance_m",
    "refinement_delay_s",
    "recheck",
    "guidance",
    "recheck_delay_s",
    "recheck_horizon_s",
    "recheck_margin_m",
}
#: Fields that are names, with their values.
_CHOICES = {"refinement": ("synchronous", "deferred", "background")}


def validate_control_settings(settings: ControlSettings, *, source: str) -> None:
    """Raises :class:`SctDrakeError` naming ``control.<part>.<field>`` for a value that is not a
    finite number, negative, or zero where it must be positive (``None``: derived, accepted)."""
    for part in fields(settings):
        values = getattr(settings, part.name)
        for item in fields(values):
            value = getattr(values, item.name)
            where = f"control.{part.name}.{item.name}"
            if value is None:  # derived from the robot
                continue
            if item.name in _CHOICES:
                if value not in _CHOICES[item.name]:
                    raise SctDrakeError(f"{source}: field '{where}' must be one of {', '.join(_CHOICES[item.name])}, got '{value}'")
                continue
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise SctDrakeError(f"{source}: field '{where}' must be a finite number, got {value}")
            if value < 0 or (value == 0 and item.name not in _MAY_BE_ZERO):
                raise SctDrakeError(f"{source}: field '{where}' must be {'>= 0' if item.name in _MAY_BE_ZERO else 'positive'}, got {value}")
    impedance = settings.impedance
    if impedance.max_discrete_damping >= 2.0:
        raise SctDrakeError(
            f"{source}: field 'control.impedance.max_discrete_damping' must be below 2 (the stability limit), got {impedance.max_discrete_damping}"
        )
    if impedance.model_period is not None:
        ratio = impedance.model_period / impedance.period
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            raise SctDrakeError(
                f"{source}: field 'control.impedance.model_period' must be a whole multiple of control.impedance.period"
                f" ({impedance.period} s), got {impedance.model_period}"
            )
    if settings.hand.period < settings.hand.control_period:
        raise SctDrakeError(f"{source}: field 'control.hand.period' must be at least control.hand.control_period")
