"""The Cartesian impedance law with null-space posture stiffness (paper sec. III, [14]).

One law, two users: the runtime ``CartesianImpedanceController`` (``sct_drake.systems.impedance``) and
the planner's ``ControllerRollout`` (``sct_drake.planning.rollout``) both call
:meth:`CartesianImpedanceLaw.torques_and_dynamics` with the same gains:

    tau = g(q) + J^T (K e - D J v) + N^T (K_n (q_n - q) - D_n v) - d v,

its damping scaled down where ``period * lambda_max(M^-1 B)`` exceeds ``gains.max_discrete_damping``
(a cheap bound first, :meth:`CartesianImpedanceLaw.rate_bound`), torques clipped to effort limits.
The terms, the bound's derivation and the caller-owned context: docs/design-notes.md. The opt-in
multi-rate form (``gains.model_period``, :meth:`CartesianImpedanceLaw.torques_held`) holds the
terms that need the mass matrix, ``N`` and the scaled ``B``, between its model updates.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import Context

from sct_drake.control.gains import impedance_gains_for
from sct_drake.control.gravity import GravityForces
from sct_drake.geometry import lapack
from sct_drake.geometry.so3 import rotation_vector_into
from sct_drake.scene.plant import SceneHandles
from sct_drake.scene.settings import ImpedanceGains


def as_slice(indices) -> slice | np.ndarray:
    """A slice for contiguous indices (a numpy view, no copy), else the index array (the law's
    and the planner's IK's arm indexing)."""
    indices = np.asarray(indices, dtype=int)
    if len(indices) and np.array_equal(indices, np.arange(indices[0], indices[0] + len(indices))):
        return slice(int(indices[0]), int(indices[0]) + len(indices))
    return indices


#: The bound must stay this far below the limit to skip the eigenvalues (rounding of the bound).
_BOUND_MARGIN = 1e-6


class HeldModel:
    """The held terms of the multi-rate law (:meth:`CartesianImpedanceLaw.torques_held`): the
    null-space projector and the joint-space damping as scaled, and when they were made (s; None:
    never). Its user keeps one per run (the controller: per Context)."""

    def __init__(self):
        self.terms: tuple[np.ndarray, np.ndarray] | None = None
        self.time: float | None = None

    def due(self, now: float, model_period: float, period: float) -> bool:
        """Whether the terms are to be made again at ``now``: none yet, a model period on (to half a
        control period: the periods' rounding), or time went back (a new run in the context)."""
        return self.terms is None or self.time is None or now < self.time or now >= self.time + model_period - 0.5 * period


class CartesianImpedanceLaw:
    """The impedance law (docs/design-notes.md) of one robot with one set of gains."""

    def __init__(self, control: SceneHandles, gains: ImpedanceGains | None = None, *, gravity: GravityForces | None = None):
        """``gravity``: gravity's forces shared with another controller of the same plant (the
        hand's; None: computed here every call)."""
        self.gains = gains = impedance_gains_for(control, gains)  # None fields: derived from the robot
        plant = control.plant
        self.plant = plant
        self._gravity = gravity
        self._frame = control.end_effector_frame
        self._world = plant.world_frame()
        self._nq = nq = plant.num_positions()
        self.arm_velocity_indices = control.arm_velocity_indices
        self.arm_position_indices = control.arm_position_indices
        self.effort_limits = control.arm_effort_limits()
        self._lower_limits = -self.effort_limits
        self._stiffness = np.array([gains.rotational_stiffness] * 3 + [gains.translational_stiffness] * 3)
        n = len(self.arm_velocity_indices)
        self._identity = np.eye(n)
        # Indexing made once: slices (views) where the arm's joints are contiguous, as they are in
        # the scenarios' robots.
        self._arm_v = as_slice(self.arm_velocity_indices)
        self._arm_q = as_slice(self.arm_position_indices)
        self._arm_v_in_x = as_slice(nq + np.asarray(self.arm_velocity_indices, dtype=int))
        self._arm_vv = (self._arm_v, self._arm_v) if isinstance(self._arm_v, slice) else np.ix_(self.arm_velocity_indices, self.arm_velocity_indices)
        self._origin = np.zeros(3)
        self._task_regularization = 1e-6 * np.eye(6)
        self._n = n
        self._damping_squared = (2.0 * gains.damping_ratio) ** 2 * self._stiffness
        self._joint_damping = gains.joint_damping * self._identity
        self._skip_below = gains.max_discrete_damping * (1.0 - _BOUND_MARGIN)
        self._powers = np.empty((2, n, n))  # M^-1 S and M^-1, for rate_bound
        self._identity_and_Jt = np.hstack((self._identity, np.zeros((n, 6))))  # [I, J^T], J^T written per call
        self._error = np.empty(6)
        #: Whether the last call scaled the damping (its eigenvalues above the limit): the next call
        #: then computes the eigenvalues first and skips the bounds if they are above it again.
        self._scaled_last = False

    @property
    def period(self) -> float:
        return self.gains.period

    def create_context(self) -> Context:
        """A plant context for :meth:`torques_and_dynamics` (built once by each user)."""
        return self.plant.CreateDefaultContext()

    def torques(self, context: Context, x: np.ndarray, X_desired: RigidTransform, q_posture: np.ndarray) -> np.ndarray:
        """Arm torques at state ``x`` (the control plant's positions and velocities)."""
        return self.torques_and_dynamics(context, x, X_desired, q_posture)[0]

    def torques_held(self, context: Context, x: np.ndarray, X_desired: RigidTransform, q_posture: np.ndarray, held: HeldModel, refresh: bool):
        """The multi-rate law's arm torques at state ``x``: with ``refresh`` (or no terms held yet)
        the full law (:meth:`torques`), whose ``N`` and ``B`` (as scaled) it keeps in ``held``;
        otherwise the same law with the held ``N`` and ``B``, and the pose, the Jacobian and
        gravity at ``x``: ``tau = g(q) + J^T K e + N_held K_n (q_n - q) - B_held v``."""
        if refresh or held.terms is None:
            tau, _, _ = self.torques_and_dynamics(context, x, X_desired, q_posture, keep=held)
            return tau
        null_projector, B = held.terms
        plant = self.plant
        plant.SetPositions(context, x[: self._nq])  # position terms only: the velocities stay as they were
        X = plant.CalcRelativeTransform(context, self._world, self._frame)
        J = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, self._frame, self._origin, self._world, self._world)[:, self._arm_v]
        gravity = -self._gravity_forces(context, x[: self._nq])[self._arm_v]
        posture_torque = self.gains.null_space_stiffness * (q_posture - x[self._arm_q])
        tau = gravity + J.T @ (self._stiffness * self._pose_error(X, X_desired)) + null_projector @ posture_torque - B @ x[self._arm_v_in_x]
        return np.minimum(np.maximum(tau, self._lower_limits), self.effort_limits)

    def _gravity_forces(self, context: Context, q: np.ndarray) -> np.ndarray:
        """Gravity's generalized forces at ``q``, the context's positions already set to it (the
        shared result where there is one: ``sct_drake.control.gravity``)."""
        if self._gravity is None:
            return self.plant.CalcGravityGeneralizedForces(context)
        return self._gravity.at(context, q, positions_set=True)

    def _pose_error(self, X: RigidTransform, X_desired: RigidTransform) -> np.ndarray:
        """(rotation vector, position) of the pose error, written in place (the law's own array)."""
        T, T_desired = X.GetAsMatrix4(), X_desired.GetAsMatrix4()
        error = self._error
        rotation_vector_into(error, T_desired[:3, :3], T[:3, :3])
        np.subtract(T_desired[:3, 3], T[:3, 3], out=error[3:])
        return error

    def torques_and_dynamics(
        self, context: Context, x: np.ndarray, X_desired: RigidTransform, q_posture: np.ndarray, *, keep: HeldModel | None = None
    ):
        """(the arm torques, the arm's mass matrix, its gravity-compensating torques) at state
        ``x``: the rollout integrates the arm with the same M and g (computed once). The context
        is left at ``x`` (positions and velocities), for the caller's further dynamics. ``keep``:
        where to hold ``N`` and the velocity feedback's ``B`` as scaled (the multi-rate law)."""
        X, J, M, gravity, M_inv, null_projector, S = self._dynamics(context, x)
        v_arm = x[self._arm_v_in_x]
        gains = self.gains
        posture_torque = gains.null_space_stiffness * (q_posture - x[self._arm_q])
        B = rate = None
        if self._scaled_last:  # the eigenvalues first (docs/design-notes.md): the bounds would not decide
            B = self._damping(null_projector, S)
            rate = self._rate(M_inv, B)
            self._scaled_last = rate > gains.max_discrete_damping
        if not self._scaled_last and self._bound_below_limit(M_inv, S):  # scale 1: -B v = -S v - d_n N v
            tau_feedback = null_projector @ (posture_torque - gains.null_space_damping * v_arm) - S @ v_arm
            if keep is not None:
                keep.terms = (null_projector, self._damping(null_projector, S))
        else:
            if B is None:
                B = self._damping(null_projector, S)
                rate = self._rate(M_inv, B)
            limit = gains.max_discrete_damping
            scale = limit / rate if rate > limit else 1.0
            self._scaled_last = rate > limit
            tau_feedback = null_projector @ posture_torque - scale * (B @ v_arm)
            if keep is not None:
                keep.terms = (null_projector, scale * B)
        tau = gravity + J.T @ (self._stiffness * self._pose_error(X, X_desired)) + tau_feedback
        return np.minimum(np.maximum(tau, self._lower_limits), self.effort_limits), M, gravity

    def hold_torques(self, context: Context, x: np.ndarray) -> np.ndarray:
        """The gravity-compensating hold at state ``x``: ``g(q) - d v`` (the joint damping only),
        clipped to the effort limits. What the controller applies when its inputs or its result
        are not finite (``sct_drake.control.faults``)."""
        q, v = x[: self._nq], x[self._nq :]
        self.plant.SetPositions(context, q)
        gravity = -self.plant.CalcGravityGeneralizedForces(context)[self.arm_velocity_indices]
        tau = gravity - self.gains.joint_damping * v[self.arm_velocity_indices]
        return np.clip(tau, -self.effort_limits, self.effort_limits)

    def damping_rate(self, context: Context, q: np.ndarray) -> float:
        """``period * lambda_max(M^-1 B)`` of the unscaled velocity feedback at ``q`` (the whole
        control plant's positions): above ``gains.max_discrete_damping`` the law scales it."""
        return self._terms(context, q, np.zeros(self.plant.num_velocities()))[-1]

    def rate_bound(self, M_inv: np.ndarray, S: np.ndarray, power: int = 8) -> float:
        """An upper bound of :meth:`damping_rate` from ``M^-1`` and ``S = J^T D J + d I`` (module
        docstring): ``period * (tr((M^-1 S)^p)^(1/p) + |d_n| tr(M^-p)^(1/p))`` for ``p`` 2 or 8."""
        if power not in (2, 8):
            raise ValueError(f"power must be 2 or 8, got {power}")
        self._load_powers(M_inv, S)
        return self._bound_of_powers(power)

    def _load_powers(self, M_inv: np.ndarray, S: np.ndarray) -> None:
        """``M^-1 S`` and ``M^-1`` into the stack the bounds take their powers of."""
        powers = self._powers
        np.matmul(M_inv, S, out=powers[0])
        powers[1] = M_inv

    def _bound_of_powers(self, power: int) -> float:
        """The bound with ``p = power`` (2 or 8) of the loaded stack (:meth:`_load_powers`)."""
        powers, period, null_damping = self._powers, self.gains.period, abs(self.gains.null_space_damping)
        if power == 2:
            traces = np.einsum("kij,kji->k", powers, powers)  # tr(X^2) = sum of lambda^2
            return period * (math.sqrt(traces[0]) + null_damping * math.sqrt(traces[1]))
        squares = powers @ powers
        fourth = squares @ squares
        traces = np.einsum("kij,kji->k", fourth, fourth)  # tr(X^8) = sum of lambda^8
        return period * (float(traces[0]) ** 0.125 + null_damping * float(traces[1]) ** 0.125)

    def _bound_below_limit(self, M_inv: np.ndarray, S: np.ndarray) -> bool:
        """Whether a bound shows the damping unscaled: ``p = 2`` first (one product, one trace),
        ``p = 8`` only where that is not enough (the bound tightens with p, to n^(1/p)); the
        product ``M^-1 S`` is made once for both."""
        self._load_powers(M_inv, S)
        return self._bound_of_powers(2) <= self._skip_below or self._bound_of_powers(8) <= self._skip_below

    def _rate(self, M_inv: np.ndarray, B: np.ndarray) -> float:
        return self.gains.period * float(np.max(lapack.eigvals(M_inv @ B).real))

    def _damping(self, null_projector: np.ndarray, S: np.ndarray) -> np.ndarray:
        """The velocity feedback in joint space, tau_damping = -B v: ``B = S + d_n N``."""
        return S + self.gains.null_space_damping * null_projector

    def _terms(self, context: Context, q: np.ndarray, v: np.ndarray):
        """(X, J, M, gravity torques, null-space projector, joint-space damping B, its rate)."""
        X, J, M, gravity, M_inv, null_projector, S = self._dynamics(context, np.concatenate([q, v]))
        B = self._damping(null_projector, S)
        return X, J, M, gravity, null_projector, B, self._rate(M_inv, B)

    def _dynamics(self, context: Context, x: np.ndarray):
        """(X, J, M, gravity torques, M^-1, null-space projector N, the damping's part
        S = J^T D J + d I) at state ``x``."""
        plant, arm_v = self.plant, self._arm_v
        plant.SetPositionsAndVelocities(context, x)
        X = plant.CalcRelativeTransform(context, self._world, self._frame)
        J = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, self._frame, self._origin, self._world, self._world)[:, arm_v]
        M = plant.CalcMassMatrix(context)[self._arm_vv]
        gravity = -self._gravity_forces(context, x[: self._nq])[arm_v]
        Jt = J.T
        # One factorisation gives M^-1 and M^-1 J^T together: M [M^-1, M^-1 J^T] = [I, J^T].
        rhs = self._identity_and_Jt
        rhs[:, self._n :] = Jt
        solved = lapack.solve_matrix(M, rhs)
        M_inv, M_inv_Jt = solved[:, : self._n], solved[:, self._n :]
        task_inertia = lapack.inv(J @ M_inv_Jt + self._task_regularization)
        # D_ii = 2 zeta sqrt(K_ii Lambda_ii), with the constant 4 zeta^2 K folded in once.
        damping = np.sqrt(self._damping_squared * np.maximum(np.diag(task_inertia), 1e-6))
        null_projector = self._identity - Jt @ (M_inv_Jt @ task_inertia).T  # I - J^T J-bar^T
        return X, J, M, gravity, M_inv, null_projector, Jt @ (damping[:, None] * J) + self._joint_damping
