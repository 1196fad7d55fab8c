"""Cartesian impedance controller with null-space posture stiffness (paper sec. III, [14])."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from sct_drake.interpolation import rotation_vector
from sct_drake.scene import SceneHandles

#: Cartesian stiffness: translation (N/m) and rotation (Nm/rad); damping ratio of both.
TRANSLATIONAL_STIFFNESS = 800.0
ROTATIONAL_STIFFNESS = 40.0
DAMPING_RATIO = 0.9
#: Null-space posture stiffness (Nm/rad) and damping (Nm s/rad).
NULL_SPACE_STIFFNESS = 8.0
NULL_SPACE_DAMPING = 2.0
#: Joint damping of the whole arm (Nm s/rad), on top of the Cartesian damping.
JOINT_DAMPING = 1.0
#: The controller is digital: torques are computed every PERIOD and held in between.
PERIOD = 0.004
#: Largest PERIOD * lambda_max(M^-1 B) of the velocity feedback B (Cartesian, null-space and joint
#: damping in joint space): explicit damping held for one period is stable below 2, and near a
#: singularity the task-space inertia (hence the Cartesian damping) grows without bound. Above
#: this the damping is scaled down to it.
MAX_DISCRETE_DAMPING = 1.0


class CartesianImpedanceController(LeafSystem):
    """Arm torques from a Cartesian spring-damper at the EE, null-space posture stiffness and
    gravity compensation of the whole arm:

        tau = g(q) + J^T (K e - D J v) + N^T (K_n (q_n - q) - D_n v) - d v,

    with e the pose error (rotation vector, position) in the world, J the EE's spatial Jacobian
    w.r.t. the arm joints, D = 2 zeta sqrt(K Lambda_ii) from the task-space inertia
    Lambda = (J M^-1 J^T)^-1, and N = I - J^T (M^-1 J^T Lambda)^T the dynamically consistent
    null-space projector, which keeps the posture task from disturbing the EE. The three damping
    terms together, -B v in joint space, are scaled down where PERIOD * lambda_max(M^-1 B) exceeds
    :data:`MAX_DISCRETE_DAMPING` (near a singularity Lambda, hence D, grows without bound, and the
    damping held over one period would flip sign every period: measured as a chattering stall). Torques are clipped
    to the actuators' effort limits. Digital: computed every :data:`PERIOD` in a discrete update and
    held in between (the first period holds zero torque until the first update at t = 0). The dynamics come from the controller's own robot-only plant
    (``make_control_plant``), one context built once.

    .. pydrake_system::

        name: CartesianImpedanceController
        input_ports:
        - robot_state
        - desired_pose
        - nullspace_posture
        output_ports:
        - arm_torques
    """

    def __init__(self, control: SceneHandles):
        super().__init__()
        plant = control.plant
        self._plant = plant
        self._context = plant.CreateDefaultContext()
        self._frame = control.end_effector_frame
        self._world = plant.world_frame()
        self._nq = plant.num_positions()
        self._arm_q = control.arm_position_indices
        self._arm_v = control.arm_velocity_indices
        self.effort_limits = control.arm_effort_limits()
        n = len(self._arm_v)
        self._state_port = self.DeclareVectorInputPort("robot_state", plant.num_positions() + plant.num_velocities())
        self._pose_port = self.DeclareAbstractInputPort("desired_pose", AbstractValue.Make(RigidTransform()))
        self._posture_port = self.DeclareVectorInputPort("nullspace_posture", n)
        self._torque_index = self.DeclareDiscreteState(n)
        self.DeclareVectorOutputPort("arm_torques", n, self._calc_torques, prerequisites_of_calc={self.discrete_state_ticket(self._torque_index)})
        self.DeclarePeriodicDiscreteUpdateEvent(PERIOD, 0.0, self._update)
        self._stiffness = np.array([ROTATIONAL_STIFFNESS] * 3 + [TRANSLATIONAL_STIFFNESS] * 3)

    def compute(self, x: np.ndarray, X_desired: RigidTransform, q_posture: np.ndarray) -> np.ndarray:
        return self.torques_and_dynamics(x, X_desired, q_posture)[0]

    def torques_and_dynamics(self, x: np.ndarray, X_desired: RigidTransform, q_posture: np.ndarray):
        """(the torques of :meth:`compute`, the arm's mass matrix, its gravity-compensating torques)
        at state ``x``: the rollout integrates the arm with the same M and g (computed once)."""
        q, v = x[: self._nq], x[self._nq:]
        X, J, M, gravity, null_projector, B, rate = self._terms(q, v)
        v_arm = v[self._arm_v]
        error = np.concatenate([rotation_vector(X_desired.rotation().matrix(), X.rotation().matrix()), X_desired.translation() - X.translation()])
        scale = MAX_DISCRETE_DAMPING / rate if rate > MAX_DISCRETE_DAMPING else 1.0
        tau_task = J.T @ (self._stiffness * error)
        tau_null = null_projector @ (NULL_SPACE_STIFFNESS * (q_posture - q[self._arm_q]))
        tau = gravity + tau_task + tau_null - scale * (B @ v_arm)
        return np.clip(tau, -self.effort_limits, self.effort_limits), M, gravity

    def damping_rate(self, q: np.ndarray) -> float:
        """PERIOD * lambda_max(M^-1 B) of the unscaled velocity feedback at ``q`` (the whole
        control plant's positions): above :data:`MAX_DISCRETE_DAMPING` the controller scales it."""
        return self._terms(q, np.zeros(self._plant.num_velocities()))[-1]

    def _terms(self, q: np.ndarray, v: np.ndarray):
        """(X, J, M, gravity torques, null-space projector, joint-space damping B, its rate)."""
        plant, context = self._plant, self._context
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        X = plant.CalcRelativeTransform(context, self._world, self._frame)
        J = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, self._frame, np.zeros(3), self._world, self._world)[:, self._arm_v]
        M = plant.CalcMassMatrix(context)[np.ix_(self._arm_v, self._arm_v)]
        gravity = -plant.CalcGravityGeneralizedForces(context)[self._arm_v]
        M_inv_Jt = np.linalg.solve(M, J.T)
        task_inertia = np.linalg.inv(J @ M_inv_Jt + 1e-6 * np.eye(6))
        damping = 2.0 * DAMPING_RATIO * np.sqrt(self._stiffness * np.maximum(np.diag(task_inertia), 1e-6))
        dynamically_consistent_inverse = M_inv_Jt @ task_inertia  # J-bar
        null_projector = np.eye(len(self._arm_v)) - J.T @ dynamically_consistent_inverse.T
        # The velocity feedback in joint space, tau_damping = -B v, kept stable at the ZOH period.
        B = J.T @ (damping[:, None] * J) + NULL_SPACE_DAMPING * null_projector + JOINT_DAMPING * np.eye(len(self._arm_v))
        rate = PERIOD * float(np.max(np.linalg.eigvals(np.linalg.solve(M, B)).real))
        return X, J, M, gravity, null_projector, B, rate

    def _update(self, context: Context, discrete_state) -> None:
        torques = self.compute(self._state_port.Eval(context), self._pose_port.Eval(context), self._posture_port.Eval(context))
        discrete_state.get_mutable_vector(self._torque_index).SetFromVector(torques)

    def _calc_torques(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._torque_index).get_value())
