"""The controller replayed on the robot, without contact (paper sec. VI-D): the impedance
controller on the robot's dynamics, or, for a joint-velocity arm (``!JacoLcm``), differential IK on
its kinematics (:class:`DiffIkRollout`); :func:`controller_rollout` picks the one the scenario's
driver runs.

A :class:`ControllerRollout` runs the runtime's own control law
(:class:`~sct_drake.control.impedance.CartesianImpedanceLaw`, the scenario's gains and period) on the
robot-only control plant behind a desired pose moving along the interpolator's slerp path, and
integrates the arm's forward dynamics (semi-implicit Euler, joint limits as stops). Contact is not
simulated: the caller checks the configurations for collisions. A held object (:class:`Payload`)
hangs its weight on the hand, as the grasped bottle does on the simulated arm: the impedance law
does not compensate it, so the arm sags by about ``weight / stiffness``. Why: docs/design-notes.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable

from sct_drake.control.diff_ik import DiffIkLaw
from sct_drake.control.impedance import CartesianImpedanceLaw
from sct_drake.geometry import lapack
from sct_drake.geometry.interpolation import interpolate_path_arrays
from sct_drake.geometry.so3 import rotation_angle
from sct_drake.scene.drivers import is_velocity
from sct_drake.scene.plant import make_control_plant
from sct_drake.scene.scenario import Scenario
from sct_drake.scene.settings import SpeedLimits, Tolerances

#: After the desired pose reaches the goal, the rollout goes on this long (s) for the EE to settle.
SETTLE_TIME_S = 0.6
#: While settling, the arm counts as at rest (the rollout ends early) when no joint moves faster
#: than this (rad/s): held for the longest settle of the planner (4 s) it moves the EE of a 1 m
#: arm by under a millimetre.
REST_SPEED_RAD_S = 2e-4


#: Over this rise (m) of the held object's centre of mass above its lift-off height, its weight
#: passes from its support to the hand (a ramp, not a step: a step would chatter at the lift-off
#: in the discrete rollout). 1 mm: a twentieth of the 2 cm transition tolerance, so where the arm
#: ends in the ramp moves a verdict by at most that.
LIFT_OFF_RAMP_M = 0.001


@dataclass(frozen=True)
class Payload:
    """An object held in the hand: its mass (kg), its centre of mass in the tool centre point's
    frame (m), and the world height (m) of that centre of mass where the object rests on its
    support (``lift_off_z``; None: it hangs in the hand already). Its weight acts at that point of
    the hand once the hand has lifted it off (:data:`LIFT_OFF_RAMP_M`); below that its support
    carries it. Its inertia is left out (the arm moves it slowly)."""

    mass_kg: float
    p_EC: np.ndarray
    lift_off_z: float | None = None

    def carried_share(self, z: float) -> float:
        """The share of the weight on the hand with the centre of mass at height ``z``."""
        if self.lift_off_z is None:
            return 1.0
        return min(max((z - self.lift_off_z) / LIFT_OFF_RAMP_M, 0.0), 1.0)


def semi_implicit_step(
    A: np.ndarray, rhs: np.ndarray, q: np.ndarray, period: float, lower: np.ndarray, upper: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """One step ``A v+ = rhs``, ``q+ = q + period v+`` with the joint stops as the plant has
    them: a joint that would pass its limit stops on it by an inelastic impulse acting on its own
    coordinate only, and the other joints' velocities are solved with it (their rows of
    ``A v+ = rhs`` hold exactly); a stopped joint's velocity is zero after the step. Clipping the
    velocity alone would drop the reaction that the stop exerts on the rest of the arm."""
    v = lapack.solve(A, rhs)
    q_next = q + period * v
    stopped = (q_next < lower) | (q_next > upper)
    if not stopped.any():
        return q_next, v
    # The stopped set grows until the re-solved free joints stay inside (at most one pass per joint).
    target = np.clip(q_next, lower, upper)
    while True:
        v_stop = (target[stopped] - q[stopped]) / period
        free = ~stopped
        v = v.copy()
        v[stopped] = v_stop
        if free.any():
            v[free] = lapack.solve(A[np.ix_(free, free)], rhs[free] - A[np.ix_(free, stopped)] @ v_stop)
        q_next = q + period * v
        passing = free & ((q_next < lower) | (q_next > upper))
        if not passing.any():
            break
        stopped = stopped | passing
        target = np.where(passing, np.clip(q_next, lower, upper), target)
    q_next = np.clip(q_next, lower, upper)  # rounding only
    v[stopped] = 0.0
    return q_next, v


class ControllerRollout:
    """Rolls the impedance-controlled arm along an EE path (see docs/design-notes.md)."""

    def __init__(self, scenario: Scenario, *, speeds: SpeedLimits | None = None):
        self.control = make_control_plant(scenario)
        self.law = CartesianImpedanceLaw(self.control, scenario.control.impedance)
        speeds = speeds or scenario.control.speeds
        self.max_linear_speed = speeds.max_linear_speed
        self.max_angular_speed = speeds.max_angular_speed
        plant = self.control.plant
        self._plant = plant
        self._context = self.law.create_context()
        self._arm_q = self.control.arm_position_indices
        self._arm_v = self.control.arm_velocity_indices
        self._lower, self._upper = self.control.arm_position_limits()
        self._damping = np.array([joint.default_damping() for joint in self.control.arm_joints])
        self._nq = plant.num_positions()
        self._arm_v_in_x = self._nq + np.asarray(self._arm_v, dtype=int)
        # (M + h D) v+ = M v + h (tau - bias): the URDF joint damping D, implicitly, at the law's period.
        self._implicit_damping = np.diag(self._damping * self.law.period)
        self._gravity_vector = plant.gravity_field().gravity_vector()

    def run(
        self,
        X_start: RigidTransform,
        X_goal: RigidTransform,
        q_arm: np.ndarray,
        q_hand: np.ndarray,
        posture: np.ndarray,
        *,
        every: int = 5,
        settle_s: float = SETTLE_TIME_S,
        stop=None,
        until_at_goal: Tolerances | None = None,
        payload: Payload | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Arm configurations every ``every`` controller periods from ``q_arm`` (at rest) while the
        desired pose moves from ``X_start`` to ``X_goal`` and then holds; and the final EE error
        (position m, rotation rad). ``q_hand``: the fingers, held still; ``settle_s``: how long the
        desired pose holds at the goal (at most: once the arm is at rest, :data:`REST_SPEED_RAD_S`,
        it would stay there). ``stop(q) -> bool``, called on every configuration returned, ends
        the rollout early (for instance at the first collision). ``until_at_goal``: the rollout
        also ends once the desired pose has arrived and the EE is within these tolerances of
        ``X_goal`` (the SCT's own transition rule, checked with the configurations returned).
        ``payload``: an object held in the hand all the way, its weight on the arm."""
        plant = self._plant
        period = self.law.period
        positions, rotations = interpolate_path_arrays(
            X_start, X_goal, max_linear_speed=self.max_linear_speed, max_angular_speed=self.max_angular_speed, time_step=period
        )
        steps = len(positions) + round(settle_s / period)
        x = np.zeros(self._nq + plant.num_velocities())
        q_full = plant.GetDefaultPositions()
        q_full[self._arm_q] = q_arm
        q_full[self.control.hand_position_indices] = q_hand
        x[: self._nq] = q_full
        q = np.array(q_arm, dtype=float)
        v = np.zeros(len(q))
        out = [q.copy()]
        if stop is not None and stop(q):
            steps = 0  # the start itself ends it
        last = len(positions) - 1
        k_desired, X_desired = None, None
        for step in range(steps):
            k = min(step, last)
            if k != k_desired:  # the desired pose moves along the path, then holds
                X_desired, k_desired = RigidTransform(RotationMatrix(rotations[k]), positions[k]), k
            q, v = self._advance(x, q, v, X_desired, posture, payload)
            if (step + 1) % every == 0 or step == steps - 1:
                out.append(q.copy())
                if stop is not None and stop(q):
                    break
                if step >= len(positions) and np.abs(v).max() < REST_SPEED_RAD_S:
                    break  # at rest behind a desired pose that no longer moves
                if until_at_goal is not None and step >= last and self._at_goal(x, q, X_goal, until_at_goal):
                    break  # the transition would fire here
        return np.array(out), np.array(self._errors(x, q, X_goal))

    def _advance(self, x: np.ndarray, q: np.ndarray, v: np.ndarray, X_desired: RigidTransform, posture: np.ndarray, payload: Payload | None):
        """One period of the arm under the runtime law from ``(q, v)`` (``x``: the plant's state,
        its arm entries set here), ``payload`` in the hand: the next ``(q, v)``."""
        x[self._arm_q] = q
        x[self._arm_v_in_x] = v
        # The runtime law, held for one period, and the arm's M and gravity torques at x.
        tau, M, gravity = self.law.torques_and_dynamics(self._context, x, X_desired, posture)
        bias = self._plant.CalcBiasTerm(self._context)[self._arm_v] + gravity  # C v - tau_g
        if payload is not None:  # the held weight, J_C^T m g at its centre of mass (not compensated), once lifted off
            frame, world = self.control.end_effector_frame, self._plant.world_frame()
            share = payload.carried_share(float(self._plant.CalcPointsPositions(self._context, frame, payload.p_EC, world)[2, 0]))
            if share > 0.0:
                J_C = self._plant.CalcJacobianTranslationalVelocity(self._context, JacobianWrtVariable.kV, frame, payload.p_EC, world, world)[
                    :, self._arm_v
                ]
                bias = bias - J_C.T @ (share * payload.mass_kg * self._gravity_vector)
        # (M + h D) v+ = M v + h (tau - bias - D v) + h D v = M v + h (tau - bias): implicit joint damping.
        period = self.law.period
        return semi_implicit_step(M + self._implicit_damping, M @ v + period * (tau - bias), q, period, self._lower, self._upper)

    def _errors(self, x: np.ndarray, q: np.ndarray, X_goal: RigidTransform) -> tuple[float, float]:
        """The EE's (position, rotation) error from ``X_goal`` with the arm at ``q`` (sets the context)."""
        x[self._arm_q] = q
        self._plant.SetPositions(self._context, x[: self._nq])
        X = self._plant.CalcRelativeTransform(self._context, self._plant.world_frame(), self.control.end_effector_frame)
        return float(np.linalg.norm(X_goal.translation() - X.translation())), rotation_angle(X_goal.rotation(), X.rotation())

    def _at_goal(self, x: np.ndarray, q: np.ndarray, X_goal: RigidTransform, tolerances: Tolerances) -> bool:
        return tolerances.at_goal(*self._errors(x, q, X_goal))


class DiffIkRollout(ControllerRollout):
    """Rolls a joint-velocity arm along an EE path under the runtime's differential IK
    (:class:`~sct_drake.control.diff_ik.DiffIkLaw`, the driver block's gains, its status period):
    the arm is taken to follow each commanded velocity within its period (the arm's own velocity
    loop closes faster than the driver's rate), so ``q+ = q + h v`` with the law's limits keeping
    it inside the joint limits. Same :meth:`run` as :class:`ControllerRollout`; a ``payload`` does
    not move it (the arm's own position loop holds the weight)."""

    def __init__(self, scenario: Scenario, *, speeds: SpeedLimits | None = None):
        self.control = make_control_plant(scenario)
        self.law = DiffIkLaw.for_driver(self.control, scenario.driver)
        speeds = speeds or scenario.control.speeds
        self.max_linear_speed = speeds.max_linear_speed
        self.max_angular_speed = speeds.max_angular_speed
        self._plant = self.control.plant
        self._context = self.law.create_context()
        self._arm_q = self.control.arm_position_indices
        self._nq = self._plant.num_positions()

    def _advance(self, x: np.ndarray, q: np.ndarray, v: np.ndarray, X_desired: RigidTransform, posture: np.ndarray, payload: Payload | None):
        """One period of the velocity arm: the law's velocities from ``v`` (the last command), and
        ``q+ = q + h v`` (a ``payload`` does not move it: the arm's position loop holds it)."""
        x[self._arm_q] = q
        v = self.law.velocities(self._context, x[: self._nq], X_desired, posture, v)
        return q + self.law.period * v, v


def controller_rollout(scenario: Scenario, *, speeds: SpeedLimits | None = None) -> ControllerRollout:
    """The rollout of the controller the scenario's driver runs: differential IK for a
    joint-velocity arm, the impedance controller otherwise."""
    if is_velocity(scenario.driver):
        return DiffIkRollout(scenario, speeds=speeds)
    return ControllerRollout(scenario, speeds=speeds)
