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
        # Per actuator, its torque's index in [arm_torques, finger_torques] (one gather per step).
        self._order = np.array([arm[joint] if joint in arm else len(arm) + hand[joint] for joint in (a.joint().index() for a in actuators)], dtype=int)
        self._arm_port = self.DeclareVectorInputPort("arm_torques", len(arm))
        self._hand_port = self.DeclareVectorInputPort("finger_torques", len(hand))
        self.DeclareVectorOutputPort("actuation", len(actuators), self._calc)

    def _calc(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(np.concatenate((self._arm_port.Eval(context), self._hand_port.Eval(context)))[self._order])
