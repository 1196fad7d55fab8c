"""A joint-space posture controller LeafSystem: a thin wrapper over ``sct_drake.control.posture``."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from sct_drake.control.posture import JointPostureLaw
from sct_drake.scene.plant import SceneHandles
from sct_drake.systems.scratch import declare_scratch


class JointPostureController(LeafSystem):
    """Holds the robot's joints at desired positions: tau = g(q) + K (q_d - q) - D v, saturated.

    The gravity torques come from the controller's own robot-only plant (``make_control_plant``)
    in a scratch context of this system, fully overwritten at every evaluation; torques are
    clipped to the actuators' effort limits.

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
        self.law = JointPostureLaw(control, stiffness=stiffness, damping=damping)
        self._scratch = declare_scratch(self, "law scratch", self.law.create_context)  # per Context
        plant = control.plant
        nq, nv = plant.num_positions(), plant.num_velocities()
        self._state_port = self.DeclareVectorInputPort("robot_state", nq + nv)
        self._desired_port = self.DeclareVectorInputPort("desired_positions", nq)
        self.DeclareVectorOutputPort("actuation", plant.num_actuators(), self._calc_actuation)

    @property
    def effort_limits(self) -> np.ndarray:
        return self.law.effort_limits.copy()

    def _calc_actuation(self, context, output: BasicVector) -> None:
        output.SetFromVector(self.law.actuation(self._scratch(context), self._state_port.Eval(context), self._desired_port.Eval(context)))
