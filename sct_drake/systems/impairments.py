"""Impaired input: what a person's hand makes of the command they intend (the simulated users).

:class:`ImpairedInput` takes an intended joystick command (``axes``, ``buttons``, ``hand``) and
outputs what reaches the joystick: a model of p(measured | intended) per axis and button whose
factors (:class:`~sct_drake.systems.impairment_models.Impairment`: deviation, tremor, spasm, range,
delay, fatigue, presses) are off at their neutral values. :func:`impaired_step` is the model, one
period at a time, as a pure function of the state, the intent and the step's random numbers (a
pure function of ``(seed, step)``). The parameters and their sources:
:mod:`sct_drake.systems.impairment_models`.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import Context, LeafSystem

from sct_drake.systems.impairment_models import (  # noqa: F401 (re-exported)
    ABLATION,
    COMBINED,
    FATIGUE_FLOOR,
    LEVELS,
    MODERATE,
    NONE,
    PERIOD_S,
    SEVERE,
    TYPES,
    Impairment,
    single_type,
    types_on,
)
from sct_drake.systems.joystick import ABORT_BUTTON, MODE_SWITCH_BUTTON, NUM_BUTTONS, PERIOD

assert abs(PERIOD - PERIOD_S) < 1e-12, "the impairment model runs at the joystick's period"
#: Random numbers are drawn in blocks of this many steps.
BLOCK = 1024
# Per step: 3 tremor normals, 1 deflection normal, 3 cross-talk normals, 6 uniforms (spasm onset,
# spasm axis, spasm sign, near press, spurious mode press, spurious abort press).
NOISE = 13
# State layout (after the delay ring's 6 per step).
STEP, TREMOR, TREMOR_BEFORE, SPASM_LEFT, SPASM_DIRECTION, MODE_LEFT, ABORT_LEFT, NEAR_IN, MODE_BEFORE = 0, 1, 4, 7, 8, 11, 12, 13, 14
EFFORT, INTENDED_EFFORT, OUTPUT = 15, 16, 17
STATE = 23


def resonator(impairment: Impairment, dt: float = PERIOD_S) -> tuple[float, float, float]:
    """``(a1, a2, g)`` of the tremor filter ``x[k+1] = a1 x[k] + a2 x[k-1] + g w[k]`` with unit
    stationary variance for unit white noise ``w`` (the AR(2) variance
    ``(1 - a2) / ((1 + a2) ((1 - a2)^2 - a1^2))``)."""
    r = math.exp(-math.pi * impairment.tremor_bandwidth_hz * dt)
    a1, a2 = 2.0 * r * math.cos(2.0 * math.pi * impairment.tremor_hz * dt), -r * r
    variance = (1.0 - a2) / ((1.0 + a2) * ((1.0 - a2) ** 2 - a1**2))
    return a1, a2, 1.0 / math.sqrt(variance)


def delay_steps(impairment: Impairment, dt: float = PERIOD_S) -> int:
    """Ring-buffer length: the output's own period of lag is part of the delay."""
    return max(int(round(impairment.delay_s / dt)) - 1, 0)


def fatigue_gain(impairment: Impairment, t: float) -> float:
    """The deflection gain at ``t`` s into the trial: ``gain (1 - fatigue_per_min t / 60)``, not
    below :data:`FATIGUE_FLOOR` of the gain."""
    return impairment.gain * max(1.0 - impairment.fatigue_per_min * t / 60.0, FATIGUE_FLOOR)


def step_probability(rate_per_min: float, dt: float = PERIOD_S) -> float:
    """The probability of a Poisson event of ``rate_per_min`` in one step."""
    return 1.0 - math.exp(-rate_per_min / 60.0 * dt)


def initial_state(impairment: Impairment) -> np.ndarray:
    return np.zeros(STATE + 6 * delay_steps(impairment))


def _finite(values, size: int) -> np.ndarray:
    values = np.asarray(values, dtype=float).reshape(size)
    return np.where(np.isfinite(values), values, 0.0)


def impaired_step(p: Impairment, s: np.ndarray, intent: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """The state after one period: ``intent`` = (axes 3, buttons 2, hand 1) intended now,
    ``noise`` the step's :data:`NOISE` random numbers; the outputs are ``s[OUTPUT:OUTPUT + 6]``."""
    s = s.copy()
    step = int(s[STEP])
    axes = np.clip(_finite(intent[:3], 3), -1.0, 1.0)
    s[INTENDED_EFFORT] += float(np.sum(np.abs(axes))) * PERIOD_S  # what the person means, before any impairment
    intent = np.concatenate([axes, np.clip(_finite(intent[3:6], 3), 0.0, 1.0)])
    n_delay = (len(s) - STATE) // 6
    if n_delay:  # delay
        ring = s[STATE:].reshape(n_delay, 6)
        slot = step % n_delay
        intent, ring[slot] = ring[slot].copy(), intent
        s[STATE:] = ring.ravel()
    u = intent[:3]
    size = float(np.linalg.norm(u))
    measured = np.zeros(3)
    if size > 1e-12:  # deviation (and fatigue): p(measured | intended) of the axes
        e = u / size
        measured = u * fatigue_gain(p, step * PERIOD_S) * (1.0 + p.deflection_noise * noise[3])
        across = noise[4:7] - float(noise[4:7] @ e) * e
        measured = measured + p.crosstalk * size * across
    if p.tremor_rms > 0:  # tremor
        a1, a2, g = resonator(p)
        x_now = s[TREMOR : TREMOR + 3].copy()
        s[TREMOR : TREMOR + 3] = a1 * x_now + a2 * s[TREMOR_BEFORE : TREMOR_BEFORE + 3] + g * noise[0:3]
        s[TREMOR_BEFORE : TREMOR_BEFORE + 3] = x_now
        measured = measured + p.tremor_rms * s[TREMOR : TREMOR + 3]
    if s[SPASM_LEFT] <= 0 and p.spasm_amplitude > 0 and noise[7] < step_probability(p.spasm_per_min):  # spasm
        s[SPASM_LEFT] = max(int(round(p.spasm_s / PERIOD_S)), 1)  # steps of the burst, this one included
        if size > 1e-12:
            direction = u / size
        else:
            direction = np.zeros(3)
            direction[min(int(noise[8] * 3), 2)] = 1.0 if noise[9] < 0.5 else -1.0
        s[SPASM_DIRECTION : SPASM_DIRECTION + 3] = direction
    if s[SPASM_LEFT] > 0:
        measured = measured + p.spasm_amplitude * s[SPASM_DIRECTION : SPASM_DIRECTION + 3]
        s[SPASM_LEFT] -= 1
    measured = np.clip(measured, -p.range_max, p.range_max)  # range
    press_steps = max(int(round(p.press_s / PERIOD_S)), 1)
    mode_intended = float(intent[3 + MODE_SWITCH_BUTTON] >= 0.5)
    if mode_intended and not s[MODE_BEFORE] and noise[10] < p.near_press_p:  # a press near an intended one
        s[NEAR_IN] = press_steps + max(int(round(p.near_press_gap_s / PERIOD_S)), 1)  # steps from the intended onset
    elif s[NEAR_IN] > 0:
        s[NEAR_IN] -= 1
        if s[NEAR_IN] == 0:
            s[MODE_LEFT] = press_steps
    s[MODE_BEFORE] = mode_intended
    buttons = (intent[3:5] >= 0.5).astype(float)
    for index, rate, u_index, button in (
        (MODE_LEFT, p.mode_press_per_min, 11, MODE_SWITCH_BUTTON),
        (ABORT_LEFT, p.abort_press_per_min, 12, ABORT_BUTTON),
    ):
        if s[index] <= 0 and noise[u_index] < step_probability(rate):  # a press out of nowhere
            s[index] = press_steps  # steps pressed, this one included
        if s[index] > 0:
            buttons[button] = 1.0
            s[index] -= 1
    measured = np.clip(measured, -1.0, 1.0)
    s[EFFORT] += float(np.sum(np.abs(measured))) * PERIOD_S
    s[OUTPUT : OUTPUT + 3], s[OUTPUT + 3 : OUTPUT + 5], s[OUTPUT + 5] = measured, buttons, float(intent[5] >= 0.5)
    s[STEP] = step + 1
    return s


class NoiseStream:
    """The random numbers of each step: a pure function of ``(seed, step)``, drawn in blocks."""

    def __init__(self, seed: int):
        self.seed = int(seed)
        self._blocks: dict[int, np.ndarray] = {}

    def __call__(self, step: int) -> np.ndarray:
        block, row = divmod(step, BLOCK)
        if block not in self._blocks:
            if len(self._blocks) > 4:
                self._blocks.clear()
            rng = np.random.default_rng([self.seed, block])
            self._blocks[block] = np.hstack([rng.standard_normal((BLOCK, 7)), rng.random((BLOCK, 6))])
        return self._blocks[block][row]


class ImpairedInput(LeafSystem):
    """An intended joystick command through an :class:`Impairment` (:func:`impaired_step`).

    ``effort``: the integral of the |axes| that reach the joystick; ``intended_effort``: of the
    |axes| the person intends (before delay, tremor or any deviation).

    .. pydrake_system::

        name: ImpairedInput
        input_ports:
        - intended_axes
        - intended_buttons
        - intended_hand
        output_ports:
        - axes
        - buttons
        - hand
        - effort
        - intended_effort
    """

    def __init__(self, impairment: Impairment = NONE, seed: int = 0):
        super().__init__()
        self.impairment, self.seed = impairment, int(seed)
        self._noise = NoiseStream(seed)
        self._axes_in = self.DeclareVectorInputPort("intended_axes", 3)
        self._buttons_in = self.DeclareVectorInputPort("intended_buttons", NUM_BUTTONS)
        self._hand_in = self.DeclareVectorInputPort("intended_hand", 1)
        self._index = self.DeclareDiscreteState(initial_state(impairment))
        ticket = {self.discrete_state_ticket(self._index)}
        for name, start, size in (("axes", OUTPUT, 3), ("buttons", OUTPUT + 3, 2), ("hand", OUTPUT + 5, 1)):
            self.DeclareVectorOutputPort(
                name, size, lambda c, o, a=start, b=start + size: o.SetFromVector(self._state(c)[a:b]), prerequisites_of_calc=ticket
            )
        for name, index in (("effort", EFFORT), ("intended_effort", INTENDED_EFFORT)):
            self.DeclareVectorOutputPort(name, 1, lambda c, o, i=index: o.SetFromVector(self._state(c)[i : i + 1]), prerequisites_of_calc=ticket)
        self.DeclarePeriodicDiscreteUpdateEvent(PERIOD_S, 0.0, self._update)

    def _state(self, context: Context) -> np.ndarray:
        return context.get_discrete_state(self._index).get_value()

    def _update(self, context: Context, discrete_state) -> None:
        s = self._state(context)
        intent = np.concatenate(
            [_finite(self._axes_in.Eval(context), 3), _finite(self._buttons_in.Eval(context), NUM_BUTTONS), _finite(self._hand_in.Eval(context), 1)]
        )
        discrete_state.get_mutable_vector(self._index).SetFromVector(impaired_step(self.impairment, s, intent, self._noise(int(s[STEP]))))
