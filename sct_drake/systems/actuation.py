"""Combines the arm's and the hand's torques into the robot's actuation vector."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import MatrixGain, Multiplexer

from sct_drake.scene.plant import SceneHandles


class RobotActuation(Diagram):
    """``arm_torques`` (scenario order of ``arm_joints``) and ``finger_torques`` (order of
    ``hand_joints``) in, the robot model instance's actuation (actuator order) out.

    A pure gather, built from Drake's C++ primitives (a ``Multiplexer`` stacking
    ``[arm_torques, finger_torques]`` and a ``MatrixGain`` with the 0/1 matrix that puts each entry
    on the actuator of its joint): evaluated every plant step, it costs no Python call.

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
        # Per actuator, its torque's index in [arm_torques, finger_torques].
        order = np.array([arm[joint] if joint in arm else len(arm) + hand[joint] for joint in (a.joint().index() for a in actuators)], dtype=int)
        gather = np.zeros((len(actuators), len(arm) + len(hand)))
        gather[np.arange(len(actuators)), order] = 1.0
        builder = DiagramBuilder()
        stack = builder.AddNamedSystem("stack", Multiplexer([len(arm), len(hand)]))
        gain = builder.AddNamedSystem("gather", MatrixGain(gather))
        builder.Connect(stack.get_output_port(), gain.get_input_port())
        builder.ExportInput(stack.get_input_port(0), "arm_torques")
        builder.ExportInput(stack.get_input_port(1), "finger_torques")
        builder.ExportOutput(gain.get_output_port(), "actuation")
        builder.BuildInto(self)
        self.set_name("RobotActuation")
