"""A joint-space posture law: PD on every robot joint plus gravity compensation, saturated.

Stiffness defaults to a fraction of each actuator's peak torque per radian of error and damping to
a fraction of the stiffness: stiff enough to hold the start posture within millimetres, soft
enough for the fingers' small inertia at the simulation time step.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Context

from sct_drake.scene.plant import SceneHandles

STIFFNESS_PER_EFFORT = 2.0  # (Nm/rad) / Nm
DAMPING_PER_STIFFNESS = 0.05  # s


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
        self.stiffness = np.asarray(stiffness) if stiffness is not None else STIFFNESS_PER_EFFORT * effort_per_velocity
        self.damping = np.asarray(damping) if damping is not None else DAMPING_PER_STIFFNESS * self.stiffness

    def create_context(self) -> Context:
        return self.plant.CreateDefaultContext()

    def actuation(self, context: Context, x: np.ndarray, q_desired: np.ndarray) -> np.ndarray:
        nq = self.plant.num_positions()
        q, v = x[:nq], x[nq:]
        self.plant.SetPositions(context, q)
        gravity = -self.plant.CalcGravityGeneralizedForces(context)
        tau = gravity + self.stiffness * (q_desired - q) - self.damping * v
        return np.clip(self._actuation_matrix.T @ tau, -self.effort_limits, self.effort_limits)
