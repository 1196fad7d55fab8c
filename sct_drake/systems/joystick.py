"""The user's low-dimensional interface: a 3-axis joystick with buttons (paper sec. III)."""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from sct_drake.control.faults import AXES_NONFINITE, AXES_OUT_OF_RANGE, BUTTONS_INVALID, checked_axes, checked_buttons, counts_dict
from sct_drake.geometry.interpolation import DEFAULT_MAX_ANGULAR_SPEED, DEFAULT_MAX_LINEAR_SPEED
from sct_drake.scene.joysticks import NUM_BUTTONS

DEAD_ZONE = 0.1
PERIOD = 0.01
TRANSLATION = 0
ROTATION = 1
#: Button order of the ``buttons`` input.
MODE_SWITCH_BUTTON = 0
ABORT_BUTTON = 1


def apply_dead_zone(axes: np.ndarray, dead_zone: float = DEAD_ZONE) -> np.ndarray:
    """Axes inside the dead zone read 0; outside, rescaled so full deflection is still 1. A sample
    with a non-finite or out-of-range axis is no command (zeros; ``sct_drake.control.faults``)."""
    axes, _ = checked_axes(axes)
    scale = 1.0 - dead_zone  # on three floats: plain Python, the same operations as numpy's
    return np.array([math.copysign(max(abs(a) - dead_zone, 0.0) / scale, a) for a in axes.tolist()])


class Joystick(LeafSystem):
    """3 axes and buttons in; the user's command out.

    ``axes`` (3, each in [-1, 1]) pass a dead zone and are rescaled (``axes`` output). In the
    default mode of shared control they command an EE twist (``twist``: angular then linear, world
    frame, at most ``max_angular_speed`` / ``max_linear_speed``): translations, or rotations about
    the EE after the mode-switch button is pressed (``control_mode``: 0 translation, 1 rotation;
    each rising edge of ``buttons[0]`` toggles it, sec. III's mode switches). ``abort`` is
    ``buttons[1]``.

    Bad input is no command (``sct_drake.control.faults``): a sample with a non-finite axis, or one beyond
    [-1, 1], gives zero axes and twist; a button that is not finite or outside [0, 1] reads as
    not pressed. Such samples are counted at every update (``faults``: ``{kind: count}``).

    .. pydrake_system::

        name: Joystick
        input_ports:
        - axes
        - buttons
        output_ports:
        - axes
        - twist
        - control_mode
        - abort
        - faults
    """

    FAULT_KINDS = (AXES_NONFINITE, AXES_OUT_OF_RANGE, BUTTONS_INVALID)

    def __init__(
        self,
        *,
        max_linear_speed: float = DEFAULT_MAX_LINEAR_SPEED,
        max_angular_speed: float = DEFAULT_MAX_ANGULAR_SPEED,
        dead_zone: float = DEAD_ZONE,
    ):
        super().__init__()
        self.max_linear_speed = max_linear_speed
        self.max_angular_speed = max_angular_speed
        self.dead_zone = dead_zone
        self._axes_port = self.DeclareVectorInputPort("axes", 3)
        self._buttons_port = self.DeclareVectorInputPort("buttons", NUM_BUTTONS)
        self._mode_index = self.DeclareDiscreteState(np.array([TRANSLATION, 0.0]))  # mode, last switch button
        # Outputs declare what they read, so Drake caches them between changes of those inputs.
        axes_ticket, mode_ticket = self.input_port_ticket(self._axes_port.get_index()), self.discrete_state_ticket(self._mode_index)
        self.DeclareVectorOutputPort("axes", 3, self._calc_axes, prerequisites_of_calc={axes_ticket})
        self.DeclareVectorOutputPort("twist", 6, self._calc_twist, prerequisites_of_calc={axes_ticket, mode_ticket})
        self.DeclareVectorOutputPort("control_mode", 1, self._calc_mode, prerequisites_of_calc={mode_ticket})
        self.DeclareVectorOutputPort("abort", 1, self._calc_abort, prerequisites_of_calc={self.input_port_ticket(self._buttons_port.get_index())})
        self._fault_index = self.DeclareDiscreteState(len(self.FAULT_KINDS))
        self.DeclareAbstractOutputPort(
            "faults", lambda: AbstractValue.Make({}), self._calc_faults, prerequisites_of_calc={self.discrete_state_ticket(self._fault_index)}
        )
        self.DeclarePeriodicDiscreteUpdateEvent(PERIOD, 0.0, self._update)

    def _calc_axes(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(apply_dead_zone(self._axes_port.Eval(context), self.dead_zone))

    def _calc_twist(self, context: Context, output: BasicVector) -> None:
        axes = apply_dead_zone(self._axes_port.Eval(context), self.dead_zone)
        mode = context.get_discrete_state(self._mode_index).get_value()[0]
        twist = np.zeros(6)
        if mode == ROTATION:
            twist[:3] = axes * self.max_angular_speed
        else:
            twist[3:] = axes * self.max_linear_speed
        output.SetFromVector(twist)

    def _calc_mode(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector([context.get_discrete_state(self._mode_index).get_value()[0]])

    def _calc_abort(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector([checked_buttons(self._buttons_port.Eval(context))[0][ABORT_BUTTON]])

    def _calc_faults(self, context: Context, output) -> None:
        output.set_value(counts_dict(context.get_discrete_state(self._fault_index).get_value(), self.FAULT_KINDS))

    def _update(self, context: Context, discrete_state) -> None:
        mode, last = context.get_discrete_state(self._mode_index).get_value()
        buttons, button_fault = checked_buttons(self._buttons_port.Eval(context))
        pressed = buttons[MODE_SWITCH_BUTTON]
        if pressed and not last:
            mode = ROTATION if mode == TRANSLATION else TRANSLATION
        discrete_state.get_mutable_vector(self._mode_index).SetFromVector([mode, pressed])
        counts = context.get_discrete_state(self._fault_index).get_value().copy()
        for fault in (checked_axes(self._axes_port.Eval(context))[1], button_fault):
            if fault is not None:
                counts[self.FAULT_KINDS.index(fault)] += 1
        discrete_state.get_mutable_vector(self._fault_index).SetFromVector(counts)
