"""The emergency stop of an arm behind an LCM driver: the e-stop channel (``lcmt_drake_signal``:
``val[0]`` presses, ``val[1]`` resets) and the joystick's abort button held, which the
supervisor (``sct_drake.systems.supervisor``) latches."""

from __future__ import annotations

import math

import drake
from pydrake.common.value import AbstractValue
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import BasicVector, Context, DiagramBuilder, LeafSystem
from pydrake.systems.lcm import LcmSubscriberSystem


class EstopSignal(LeafSystem):
    """An ``lcmt_drake_signal`` in, ``estop`` (``val[0]``) and ``reset`` (``val[1]``) out, 0 until
    a signal came (a value that is not finite presses the e-stop)."""

    def __init__(self):
        super().__init__()
        self.DeclareAbstractInputPort("signal", AbstractValue.Make(drake.lcmt_drake_signal()))
        self.DeclareVectorOutputPort("estop", 1, lambda context, out: out.SetFromVector([self._value(context, 0)]))
        self.DeclareVectorOutputPort("reset", 1, lambda context, out: out.SetFromVector([self._value(context, 1)]))

    def _value(self, context: Context, index: int) -> float:
        signal = self.get_input_port().Eval(context)
        if signal.dim <= index:
            return 0.0
        value = float(signal.val[index])
        return value if math.isfinite(value) else (1.0 if index == 0 else 0.0)


def add_estop(builder: DiagramBuilder, channel: str, lcm: DrakeLcm) -> EstopSignal:
    """The e-stop channel's subscriber in ``builder`` and its :class:`EstopSignal` (returned)."""
    subscriber = builder.AddNamedSystem("estop_subscriber", LcmSubscriberSystem.Make(channel=channel, lcm_type=drake.lcmt_drake_signal, lcm=lcm))
    signal = EstopSignal()
    signal.set_name("estop")
    builder.AddSystem(signal)
    builder.Connect(subscriber.get_output_port(), signal.get_input_port())
    return signal


#: The joystick's abort button held this long (s) presses the e-stop (the person in the chair can
#: stop the arm without the e-stop channel); a short press only aborts the task.
ABORT_HOLD_ESTOP_S = 1.0


class EstopFromAbort(LeafSystem):
    """The e-stop the supervisor sees: the e-stop channel's, or the joystick's ``abort`` held for
    :data:`ABORT_HOLD_ESTOP_S` (checked every ``period``). The supervisor latches it; a reset comes
    from the channel.

    .. pydrake_system::

        name: EstopFromAbort
        input_ports:
        - channel_estop
        - abort
        output_ports:
        - estop
    """

    def __init__(self, *, period: float = 0.01, hold_s: float = ABORT_HOLD_ESTOP_S):
        super().__init__()
        self._hold_s, self._period = hold_s, period
        self._channel = self.DeclareVectorInputPort("channel_estop", 1)
        self._abort = self.DeclareVectorInputPort("abort", 1)
        self._held = self.DeclareDiscreteState(1)  # how long the abort has been held (s)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("estop", 1, self._calc, prerequisites_of_calc={self.all_sources_ticket()})

    def _update(self, context: Context, discrete_state) -> None:
        held = float(context.get_discrete_state(self._held).get_value()[0])
        pressed = float(self._abort.Eval(context)[0]) > 0.5
        discrete_state.get_mutable_vector(self._held).SetFromVector([held + self._period if pressed else 0.0])

    def _calc(self, context: Context, output: BasicVector) -> None:
        held = float(context.get_discrete_state(self._held).get_value()[0])
        channel = float(self._channel.Eval(context)[0])
        output.SetFromVector([1.0 if channel > 0.5 or held >= self._hold_s - 1e-9 else 0.0])
