"""Run-time input checks: a bad sample is no command, counted, never a crash or a runaway.

Every value that enters the control loop from outside (joystick axes and buttons, commanded pose,
measured state, hand command) is checked where it enters, by the functions below; a bad sample is
"no command" for that tick and counted by kind (:data:`FAULT_KINDS`) on each checking system's
``faults`` output port. The kinds and what each replaces: docs/design-notes.md.
Pure numpy; the lowest layer of the package.
"""

from __future__ import annotations

import math

import numpy as np

AXES_NONFINITE = "axes_nonfinite"
AXES_OUT_OF_RANGE = "axes_out_of_range"
BUTTONS_INVALID = "buttons_invalid"
COMMAND_NONFINITE = "command_nonfinite"
STATE_NONFINITE = "state_nonfinite"
TORQUE_NONFINITE = "torque_nonfinite"
HAND_COMMAND_INVALID = "hand_command_invalid"
FAULT_KINDS = (AXES_NONFINITE, AXES_OUT_OF_RANGE, BUTTONS_INVALID, COMMAND_NONFINITE, STATE_NONFINITE, TORQUE_NONFINITE, HAND_COMMAND_INVALID)

#: An axis may exceed [-1, 1] by this much (round-off of a device or a recording) and is clipped.
AXIS_SLACK = 1e-6
#: A source that has not heard from the user for this long (s) gives a zero command.
NO_INPUT_TIMEOUT_S = 0.25


# The checks run several times per control period on a handful of numbers: plain Python on
# the few entries of a joystick sample, one numpy reduction per state vector.


def checked_axes(axes) -> tuple[np.ndarray, str | None]:
    """``(axes, fault)``: the axes clipped to ``[-1, 1]``, or zeros and the fault's kind when one is
    not finite or out of range (the whole sample is then no command)."""
    values = [float(a) for a in axes]
    if not all(math.isfinite(v) for v in values):
        return np.zeros(len(values)), AXES_NONFINITE
    if any(abs(v) > 1.0 + AXIS_SLACK for v in values):
        return np.zeros(len(values)), AXES_OUT_OF_RANGE
    return np.array([min(max(v, -1.0), 1.0) for v in values]), None


def checked_buttons(buttons) -> tuple[np.ndarray, str | None]:
    """``(pressed, fault)``: 1.0 for a button at 0.5 or more, else 0.0; a button that is not finite
    or outside ``[0, 1]`` reads as not pressed, and the fault is reported."""
    values = [float(b) for b in buttons]
    valid = [-AXIS_SLACK <= v <= 1.0 + AXIS_SLACK for v in values]  # False for NaN
    pressed = np.array([1.0 if ok and v >= 0.5 else 0.0 for ok, v in zip(valid, values)])
    return pressed, None if all(valid) else BUTTONS_INVALID


def all_finite(*arrays) -> bool:
    """Whether every entry of every array is finite.

    One dot product per array (a NaN or an infinity makes ``x . x`` NaN or infinite): the check
    runs several times per control period on short vectors. An entry beyond ``1e154`` in
    magnitude also reads as not finite (its square overflows): no physical value of the loop is
    near it."""
    for array in arrays:
        if type(array) is np.ndarray:  # the array's own dot, on a view in memory order (no copy)
            flat = array if array.ndim == 1 else array.ravel(order="K")
            square = flat.dot(flat)
        else:
            flat = np.ravel(array)
            square = flat @ flat
        if not math.isfinite(square):
            return False
    return True


def pose_is_finite(X) -> bool:
    """Whether a RigidTransform has only finite entries (as :func:`all_finite`)."""
    return all_finite(X.GetAsMatrix4())


def counts_dict(counts: np.ndarray, kinds: tuple[str, ...]) -> dict:
    """``{kind: count}`` of the non-zero counts."""
    return {kind: int(count) for kind, count in zip(kinds, counts) if count}


def add_counts(total: dict, more: dict) -> dict:
    """The sum of two ``{kind: count}`` dicts."""
    result = dict(total)
    for kind, count in more.items():
        result[kind] = result.get(kind, 0) + int(count)
    return result
