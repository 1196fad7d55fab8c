"""Commands stamped with the wall clock (``sct-drake run``): the same fields as Drake's own
senders, ``utime`` in microseconds since the epoch, as drake-franka-driver compares it."""

import time

import drake
import numpy as np
import pytest
from pydrake.lcm import DrakeLcm
from pydrake.manipulation import IiwaCommandSender, IiwaControlMode, PandaCommandSender, PandaControlMode
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmPublisherSystem
from pydrake.systems.primitives import ConstantVectorSource

from sct_drake.station.lcm_stamp import IiwaCommandPacker, PandaTorqueCommandPacker, command_utime

TORQUES = [0.5, -1.25, 2.0, 0.0, 3.5, -0.75, 0.125]
POSITIONS = [0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.7]


def _published(pairs, lcm_type, *, at: float = 0.25):
    """Each ``(name, sender, cpp)`` published once at time ``at`` on its own channel of one
    memq bus; the decoded messages by name."""
    bus = DrakeLcm("memq://")
    builder = DiagramBuilder()
    received = {}
    for name, sender, cpp in pairs:
        builder.AddSystem(sender)
        for port_name, values in (("torque", TORQUES), ("position", POSITIONS)):
            if sender.HasInputPort(port_name):
                source = builder.AddSystem(ConstantVectorSource(values))
                builder.Connect(source.get_output_port(), sender.GetInputPort(port_name))
        publisher = builder.AddSystem(LcmPublisherSystem.Make(channel=name, lcm_type=lcm_type, lcm=bus, use_cpp_serializer=cpp))
        builder.Connect(sender.get_output_port(), publisher.get_input_port())
        bus.Subscribe(name, lambda data, name=name: received.__setitem__(name, lcm_type.decode(data)))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    context.SetTime(at)
    diagram.ForcedPublish(context)
    bus.HandleSubscriptions(0)
    return received


def _fields(message):
    return {slot: getattr(message, slot) for slot in message.__slots__ if slot != "utime"}


def test_the_panda_packer_fills_the_fields_drakes_torque_sender_fills_and_stamps_the_diagram_time_when_asked():
    got = _published(
        [("drake", PandaCommandSender(7, PandaControlMode.kTorque), True), ("ours", PandaTorqueCommandPacker(7, clock="diagram"), False)],
        drake.lcmt_panda_command,
    )
    assert _fields(got["ours"]) == _fields(got["drake"])
    assert got["ours"].utime == got["drake"].utime == 250000
    np.testing.assert_allclose(got["ours"].joint_torque, TORQUES)


@pytest.mark.parametrize("mode, with_position", [(IiwaControlMode.kPositionAndTorque, True), (IiwaControlMode.kTorqueOnly, False)])
def test_the_iiwa_packer_fills_the_fields_drakes_sender_fills_in_its_mode(mode, with_position):
    got = _published(
        [
            ("drake", IiwaCommandSender(num_joints=7, control_mode=mode), True),
            ("ours", IiwaCommandPacker(7, with_position=with_position, clock="diagram"), False),
        ],
        drake.lcmt_iiwa_command,
    )
    assert _fields(got["ours"]) == _fields(got["drake"])
    assert got["ours"].utime == got["drake"].utime


def test_wall_clock_commands_carry_the_epoch_in_microseconds_as_the_franka_driver_compares_them():
    before = time.time_ns() // 1000
    got = _published([("ours", PandaTorqueCommandPacker(7), False)], drake.lcmt_panda_command, at=0.25)
    after = time.time_ns() // 1000
    assert before <= got["ours"].utime <= after  # not 250000: the driver's --expire_sec would drop that
    assert got["ours"].control_mode_expected == drake.lcmt_panda_status.CONTROL_MODE_TORQUE


def test_a_clock_that_is_neither_diagram_nor_wall_is_refused():
    with pytest.raises(ValueError, match="clock must be one of"):
        PandaTorqueCommandPacker(7, clock="gps")
    assert command_utime(None, "wall") > 1_600_000_000_000_000  # after 2020, in microseconds
