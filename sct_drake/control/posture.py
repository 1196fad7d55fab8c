"""A joint-space posture law: PD on every robot joint plus gravity compensation, saturated.

Stiffness defaults to a fraction of each actuator's peak torque per radian of error and damping to
a fraction of the stiffness: stiff enough to hold the start posture within millimetres. Both are
bounded by the joint's own inertia (``I = 1 / (M^-1)_ii``, the other joints free) at the
simulation's time step ``h``, because the plant applies the law's torque over a whole step
(explicit feedback): with ``a = D h / I`` and ``c = K h^2 / I``
the step is stable for ``a < 2`` and ``c < 4 - 2a``, and the bounds ``a <= 1`` (the velocity's
error gone in one step, no ringing) and ``c <= 1`` keep it so. A vendor's light wrist or finger
(Alex's 0.25 kg gripper yaw: ``a`` was 5.3) rang up to NaN without them.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Context

from sct_drake.scene.plant import SceneHandles

STIFFNESS_PER_EFFORT = 2.0  # (Nm/rad) / Nm
DAMPING_PER_STIFFNESS = 0.05  # s
#: Largest ``D h / I`` and ``K h^2 / I`` of a joint (module docstring).
MAX_STEP_DAMPING = 1.0
MAX_STEP_STIFFNESS = 1.0


class JointPostureLaw:
    """``u = B^T (g(q) + K (q_d - q) - D v)``, clipped to the effort limits, on the robot-only plant."""

    def __init__(self, control: SceneHandles, *, stiffness: np.ndarray | None = None, damping: np.ndarray | None = None):
        plant = control.plant
        self.plant = plant
        nq, nv = plant.num_positions(), plant.num_velocities()
        if nq != nv:
            raise ValueError("JointPostureLaw needs a robot with one position per velocity")
        self._actuation_matrix = plant.MakeActuationMatrix()  # tau = B u
        self.effort_limits = np.array([plant.get_joint_actuator(i).effort_limit() for i in plant.GetJointActuatorIndices()])
        effort_per_velocity = self._actuation_matrix @ self.effort_limits  # actuators are one per joint here
        stiffness = np.asarray(stiffness) if stiffness is not None else STIFFNESS_PER_EFFORT * effort_per_velocity
        damping = np.asarray(damping) if damping is not None else DAMPING_PER_STIFFNESS * stiffness
        # Stable at the plant's step (module docstring): the joint's inertia at the start posture.
        h = control.scenario.plant_config.time_step  # > 0: the scenario's plant_config is discrete
        inertia = 1.0 / np.diag(np.linalg.inv(plant.CalcMassMatrix(plant.CreateDefaultContext())))  # each joint's, the others free
        self.stiffness = np.minimum(stiffness, MAX_STEP_STIFFNESS * inertia / h**2)
        self.damping = np.minimum(damping, MAX_STEP_DAMPING * inertia / h)

    def create_context(self) -> Context:
        return self.plant.CreateDefaultContext()

    def actuation(self, context: Context, x: np.ndarray, q_desired: np.ndarray) -> np.ndarray:
        nq = self.plant.num_positions()
        q, v = x[:nq], x[nq:]
        self.plant.SetPositions(context, q)
        gravity = -self.plant.CalcGravityGeneralizedForces(context)
        tau = gravity + self.stiffness * (q_desired - q) - self.damping * v
        return np.clip(self._actuation_matrix.T @ tau, -self.effort_limits, self.effort_limits)
