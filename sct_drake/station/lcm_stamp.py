"""Command messages stamped with the wall clock, as a real arm's driver reads them.

Drake's ``PandaCommandSender`` and ``IiwaCommandSender`` stamp ``utime`` with the diagram's time
(microseconds from 0). drake-franka-driver compares a command's ``utime`` with its own
``system_clock`` (microseconds since the epoch) and drops a command older than ``--expire_sec``
(0.1 s by default): against the real driver every command so stamped has expired, and the arm
would stay still. ``sct-drake run`` therefore packs its torque commands here, with ``utime`` from
the wall clock; ``simulate --through-lcm`` keeps Drake's senders (the diagram's time: a rerun is
identical). The simulated drivers take either: a command is fresh when its ``utime`` changed.
"""

from __future__ import annotations

import time

import drake
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Context, LeafSystem

#: How a controller stamps its commands: the diagram's time, or the wall clock (a real driver).
COMMAND_CLOCKS = ("diagram", "wall")


def command_utime(context: Context, clock: str) -> int:
    """A command's ``utime`` (us): the diagram's time, or the wall clock since the epoch."""
    if clock == "wall":
        return time.time_ns() // 1000
    return int(round(context.get_time() * 1e6))


class PandaTorqueCommandPacker(LeafSystem):
    """``torque`` in (one per actuated joint), an ``lcmt_panda_command`` in torque mode out,
    stamped by ``clock`` (:data:`COMMAND_CLOCKS`): the fields Drake's ``PandaCommandSender``
    (torque mode) fills, published with the Python serializer."""

    def __init__(self, num_joints: int, *, clock: str = "wall"):
        super().__init__()
        if clock not in COMMAND_CLOCKS:
            raise ValueError(f"clock must be one of {COMMAND_CLOCKS}, got {clock!r}")
        self._n, self._clock = num_joints, clock
        self.DeclareVectorInputPort("torque", num_joints)
        self.DeclareAbstractOutputPort("lcmt_panda_command", lambda: AbstractValue.Make(drake.lcmt_panda_command()), self._calc)

    def _calc(self, context: Context, output) -> None:
        message = drake.lcmt_panda_command()
        message.utime = command_utime(context, self._clock)
        message.control_mode_expected = drake.lcmt_panda_status.CONTROL_MODE_TORQUE
        message.num_joint_position, message.joint_position = 0, []
        message.num_joint_velocity, message.joint_velocity = 0, []
        message.num_joint_torque = self._n
        message.joint_torque = [float(value) for value in self.get_input_port().Eval(context)]
        output.set_value(message)


class IiwaCommandPacker(LeafSystem):
    """``torque`` (and, with ``with_position``, ``position``) in, an ``lcmt_iiwa_command`` out,
    stamped by ``clock``: the fields Drake's ``IiwaCommandSender`` fills in its mode."""

    def __init__(self, num_joints: int, *, with_position: bool, clock: str = "wall"):
        super().__init__()
        if clock not in COMMAND_CLOCKS:
            raise ValueError(f"clock must be one of {COMMAND_CLOCKS}, got {clock!r}")
        self._n, self._clock, self._with_position = num_joints, clock, with_position
        if with_position:
            self.DeclareVectorInputPort("position", num_joints)
        self.DeclareVectorInputPort("torque", num_joints)
        self.DeclareAbstractOutputPort("lcmt_iiwa_command", lambda: AbstractValue.Make(drake.lcmt_iiwa_command()), self._calc)

    def _calc(self, context: Context, output) -> None:
        message = drake.lcmt_iiwa_command()
        message.utime = command_utime(context, self._clock)
        position = [float(value) for value in self.GetInputPort("position").Eval(context)] if self._with_position else []
        message.num_joints, message.joint_position = len(position), position
        message.num_torques = self._n
        message.joint_torque = [float(value) for value in self.GetInputPort("torque").Eval(context)]
        output.set_value(message)
