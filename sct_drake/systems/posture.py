"""A joint-space posture controller: PD on every robot joint plus gravity compensation."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from sct_drake.scene import SceneHandles

# Stiffness as a fraction of each actuator's peak torque per radian of error, and damping as a
# fraction of the stiffness: stiff enough to hold the start posture within millimetres, soft
# enough for the fingers' small inertia at the simulation time step.
STIFFNESS_PER_EFFORT = 2.0  # (Nm/rad) / Nm
DAMPING_PER_STIFFNESS = 0.05  # s


class JointPostureController(LeafSystem):
    """Holds the robot's joints at desired positions: tau = g(q) + K (q_d - q) - D v, saturated.

    The gravity torques come from the controller's own robot-only plant (``make_control_plant``)
    and one context of it built once; torques are clipped to the actuators' effort limits.

    .. pydrake_system::

        name: JointPostureController
        input_ports:
        - robot_state
        - desired_positions
        output_ports:
        - actuation
    """

    def __init__(self, control: SceneHandles, *, stiffness: np.ndarray | None = None, damping: np.ndarray | None = None):
        super().__init__()
        self._plant = control.plant
        self._plant_context = self._plant.CreateDefaultContext()
        nq, nv = self._plant.num_positions(), self._plant.num_velocities()
        if nq != nv:
            raise ValueError("JointPostureController needs a robot with one position per velocity")
        self._actuation_matrix = self._plant.MakeActuationMatrix()  # tau = B u
        self._effort_limits = np.array(
            [self._plant.get_joint_actuator(i).effort_limit() for i in self._plant.GetJointActuatorIndices()]
        )
        # Per-velocity effort limits (actuators are one per joint here).
        effort_per_velocity = self._actuation_matrix @ self._effort_limits
        self._stiffness = np.asarray(stiffness) if stiffness is not None else STIFFNESS_PER_EFFORT * effort_per_velocity
        self._damping = np.asarray(damping) if damping is not None else DAMPING_PER_STIFFNESS * self._stiffness
        self._state_port = self.DeclareVectorInputPort("robot_state", nq + nv)
        self._desired_port = self.DeclareVectorInputPort("desired_positions", nq)
        self.DeclareVectorOutputPort("actuation", self._plant.num_actuators(), self._calc_actuation)

    @property
    def effort_limits(self) -> np.ndarray:
        return self._effort_limits.copy()

    def _calc_actuation(self, context, output: BasicVector) -> None:
        x = self._state_port.Eval(context)
        nq = self._plant.num_positions()
        q, v = x[:nq], x[nq:]
        q_desired = self._desired_port.Eval(context)
        self._plant.SetPositions(self._plant_context, q)
        gravity = -self._plant.CalcGravityGeneralizedForces(self._plant_context)
        tau = gravity + self._stiffness * (q_desired - q) - self._damping * v
        u = self._actuation_matrix.T @ tau
        output.SetFromVector(np.clip(u, -self._effort_limits, self._effort_limits))
