"""Combines the arm's and the hand's torques into the robot's actuation vector."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from sct_drake.scene import SceneHandles


class RobotActuation(LeafSystem):
    """``arm_torques`` (scenario order of ``arm_joints``) and ``finger_torques`` (order of
    ``hand_joints``) in, the robot model instance's actuation (actuator order) out.

    .. pydrake_system::

        name: RobotActuation
        input_ports:
        - arm_torques
        - finger_torques
        output_ports:
        - actuation
    """

    def __init__(self, handles: SceneHandles):
        super().__init__()
        plant = handles.plant
        arm = {joint.index(): i for i, joint in enumerate(handles.arm_joints)}
        hand = {joint.index(): i for i, joint in enumerate(handles.hand_joints)}
        actuators = [plant.get_joint_actuator(index) for index in plant.GetJointActuatorIndices(handles.robot)]
        self._sources = []  # (0 arm / 1 hand, index) per actuator
        for actuator in actuators:
            joint = actuator.joint().index()
            self._sources.append((0, arm[joint]) if joint in arm else (1, hand[joint]))
        self._arm_port = self.DeclareVectorInputPort("arm_torques", len(arm))
        self._hand_port = self.DeclareVectorInputPort("finger_torques", len(hand))
        self.DeclareVectorOutputPort("actuation", len(actuators), self._calc)

    def _calc(self, context: Context, output: BasicVector) -> None:
        parts = (self._arm_port.Eval(context), self._hand_port.Eval(context))
        output.SetFromVector(np.array([parts[source][index] for source, index in self._sources]))
