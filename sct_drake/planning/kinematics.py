"""The arm's kinematics on the planning context, and the connect step's local IK (paper sec. V-A).

:class:`ArmKinematics` holds what every waypoint of :meth:`~sct_drake.planning.connect.Connector.connect`
needs, made once. :meth:`ArmKinematics.solve` is the damped-least-squares IK (Buss [32]) with
joint-limit avoidance as the secondary task:

    dq = J^T (J J^T + DAMPING^2 I)^-1 (e - J g) + g,   g = NULL_SPACE_GAIN (q_posture - q) + LIMIT_REPULSION_GAIN r(q),

the step scaled to at most ``MAX_JOINT_STEP`` per joint, then clipped to the limits. It is bit for
bit the plain formulation, with less Python around it (docs/design-notes.md).
"""

from __future__ import annotations

import math
import time

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable

from sct_drake.control.impedance import as_slice
from sct_drake.geometry import lapack
from sct_drake.geometry.so3 import rotation_vector_into
from sct_drake.planning.phases import PhaseTimes

#: Damping of the least squares (Buss): dq = J^T (J J^T + DAMPING^2 I)^-1 e.
DAMPING = 0.02
#: Gains of the null-space task per IK iteration: posture attraction (1/iteration) and joint-limit
#: repulsion inside the margin (1/iteration); the margin as a fraction of each joint's range.
NULL_SPACE_GAIN = 0.1
LIMIT_REPULSION_GAIN = 0.5
LIMIT_MARGIN_FRACTION = 0.08
#: Largest joint change of one IK iteration (rad); bigger steps are scaled down.
MAX_JOINT_STEP = 0.2
MAX_IK_ITERATIONS = 8
#: A joint within this of its limit counts as at the limit.
JOINT_LIMIT_MARGIN = 1e-3


class ArmKinematics:
    """Forward kinematics, Jacobian and local IK of the arm on one planning model's context.

    ``q_full`` is the whole plant configuration the context holds (arm, hand, objects); only its
    arm entries change here. ``times``: where the IK's seconds are added (``times.ik``).
    """

    def __init__(self, model, *, times: PhaseTimes | None = None):
        handles = model.handles
        self.plant = model.plant
        self.context = model.plant_context
        self.frame = handles.end_effector_frame
        self.world = self.plant.world_frame()
        self.times = times or PhaseTimes()
        self.arm_indices = np.asarray(handles.arm_position_indices, dtype=int)
        self._arm = as_slice(self.arm_indices)
        self._arm_v = as_slice(handles.arm_velocity_indices)
        self.lower, self.upper = (np.asarray(limit, dtype=float) for limit in handles.arm_position_limits())
        # A continuous joint (no limits, a vendor's URDF) has no centre to attract to nor limit to
        # keep off: centre 0, no margin (the limited joints' values are those of the formulas).
        limited = np.isfinite(self.lower) & np.isfinite(self.upper)
        with np.errstate(invalid="ignore"):  # inf - inf where a joint is continuous: replaced below
            self.centre = np.where(limited, (self.lower + self.upper) / 2.0, 0.0)
            self.margin = np.where(limited, LIMIT_MARGIN_FRACTION * (self.upper - self.lower), 0.0)
            self._low_edge = self.lower + self.margin  # the repulsion acts below this ...
            self._high_edge = self.upper - self.margin  # ... and above this
            self._at_lower = self.lower + JOINT_LIMIT_MARGIN
            self._at_upper = self.upper - JOINT_LIMIT_MARGIN
            # Strictly between the edges (with 1e-9 to spare for the rounding of centre and
            # half-width): the limit repulsion is exactly zero, and is not computed.
            self._inner_centre = np.where(limited, (self._low_edge + self._high_edge) / 2.0, 0.0)
            self._inner_half_width = np.where(limited, (self._high_edge - self._low_edge) / 2.0 - 1e-9, np.inf)
        self._damping_identity = DAMPING**2 * np.eye(6)
        self._origin = np.zeros(3)
        self.no_limit = np.zeros(len(self.arm_indices), dtype=bool)
        self.posture = self.centre.copy()
        self.q_full = self.plant.GetPositions(self.context).copy()
        #: (q, X, J) where :meth:`solve` last stopped, valid while the context holds that q.
        self.cache = None
        #: Whether the last :meth:`solve` left the context at the q it returned (it set it there
        #: itself, and nothing has set the context since, if the caller says so).
        self.context_at_result = False
        #: Whether the last :meth:`solve` made a step (its q then lies within the limits: clipped).
        self.clipped = False

    # -- the context ---------------------------------------------------------------------------
    def set_configuration(self, q_full: np.ndarray) -> None:
        self.q_full = np.array(q_full, dtype=float)
        self.plant.SetPositions(self.context, self.q_full)
        self.cache = None

    def set_arm(self, q_arm: np.ndarray) -> None:
        self.q_full[self._arm] = q_arm
        self.plant.SetPositions(self.context, self.q_full)

    def arm(self) -> np.ndarray:
        return self.q_full[self._arm].copy()

    def pose(self):
        return self.plant.CalcRelativeTransform(self.context, self.world, self.frame)

    def jacobian(self) -> np.ndarray:
        """The EE's spatial-velocity Jacobian (world frame) w.r.t. the arm's velocities."""
        J = self.plant.CalcJacobianSpatialVelocity(self.context, JacobianWrtVariable.kV, self.frame, self._origin, self.world, self.world)
        return J[:, self._arm_v]

    def manipulability(self, J: np.ndarray) -> float:
        """sqrt(det(J J^T))."""
        return math.sqrt(max(lapack.det(J @ J.T), 0.0))

    def outside_limits(self, q_arm: np.ndarray, tolerance: float = 1e-9) -> np.ndarray:
        return (q_arm < self.lower - tolerance) | (q_arm > self.upper + tolerance)

    # -- the IK ---------------------------------------------------------------------------------
    def null_space_gradient(self, q: np.ndarray) -> np.ndarray:
        """The secondary task's joint step: toward the posture, and away from limits nearby."""
        step = NULL_SPACE_GAIN * (self.posture - q)
        step += LIMIT_REPULSION_GAIN * (np.maximum(self._low_edge - q, 0.0) - np.maximum(q - self._high_edge, 0.0))
        return step

    def solve(self, p_target: np.ndarray, R_target: np.ndarray, q_arm: np.ndarray, converged_position: float, converged_rotation: float):
        """The IK from ``q_arm`` toward the pose (``p_target``, ``R_target``), iterating until the
        errors are below the convergence pair or :data:`MAX_IK_ITERATIONS` steps. Returns (q,
        position error, rotation error, joints at a limit, the Jacobian at q); the context is left
        at q (or at the cached q it started from)."""
        started = time.perf_counter()
        plant, context, world, frame, q_full, arm = self.plant, self.context, self.world, self.frame, self.q_full, self._arm
        q = np.array(q_arm, dtype=float)
        error = np.empty(6)
        rotation_part, position_part = error[:3], error[3:]  # views, made once
        self.clipped = False
        for iteration in range(MAX_IK_ITERATIONS + 1):
            cached = self.cache
            if iteration == 0 and cached is not None and cached[0].shape == q.shape and (cached[0] == q).all():
                X, J = cached[1], cached[2]  # the previous waypoint ended here
                self.context_at_result = False  # (the context may hold something else since)
            else:
                self.context_at_result = True
                q_full[arm] = q
                plant.SetPositions(context, q_full)
                X = plant.CalcRelativeTransform(context, world, frame)
                J = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, frame, self._origin, world, world)[:, self._arm_v]
            rotation_vector_into(error, R_target, X.rotation().matrix())
            np.subtract(p_target, X.translation(), out=position_part)
            rotation_error = math.sqrt(rotation_part @ rotation_part)
            position_error = math.sqrt(position_part @ position_part)
            if (position_error < converged_position and rotation_error < converged_rotation) or iteration == MAX_IK_ITERATIONS:
                break
            gradient = NULL_SPACE_GAIN * (self.posture - q)
            if not (np.abs(q - self._inner_centre) < self._inner_half_width).all():  # else the repulsion is exactly zero
                gradient += LIMIT_REPULSION_GAIN * (np.maximum(self._low_edge - q, 0.0) - np.maximum(q - self._high_edge, 0.0))
            dq = J.T @ lapack.solve(J @ J.T + self._damping_identity, error - J @ gradient)
            dq += gradient
            largest = np.abs(dq).max()
            if largest > MAX_JOINT_STEP:
                dq *= MAX_JOINT_STEP / largest
            q += dq
            np.minimum(np.maximum(q, self.lower, out=q), self.upper, out=q)  # np.clip
            self.clipped = True
        # Joints at a limit after the last step (clipping changes no answer: a value beyond a limit
        # lands on it, within the margin); none when no step was made.
        at_limit = (q <= self._at_lower) | (q >= self._at_upper) if self.clipped else self.no_limit
        self.cache = (q.copy(), X, J)
        self.times.ik += time.perf_counter() - started
        return q, position_error, rotation_error, at_limit, J
