"""Impaired input: what a person's hand makes of the command they intend (the simulated users).

:class:`ImpairedInput` takes an intended joystick command (``axes``, ``buttons``, ``hand``) and
outputs what reaches the joystick after impairments that can be combined (:class:`Impairment`, each
off at zero): a dead band of intent, a reaction delay, moments of no input, tremor, drift and
unintended presses. Every random number is a pure function of ``(seed, step)``. The named levels
are :data:`LEVELS`. The models and their parameters: docs/design-notes.md.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from pydrake.systems.framework import Context, LeafSystem

from sct_drake.systems.joystick import ABORT_BUTTON, MODE_SWITCH_BUTTON, NUM_BUTTONS, PERIOD

PERIOD_S = PERIOD
#: Random numbers are drawn in blocks of this many steps.
BLOCK = 1024
# Per step: 3 tremor normals, 3 drift normals, 3 uniforms (mode press, abort press, pause onset), 1 exponential.
_NOISE = 10


@dataclass(frozen=True)
class Impairment:
    """The parameters of :class:`ImpairedInput` (see docs/design-notes.md); all off by default."""

    name: str = "custom"
    tremor_rms: float = 0.0
    tremor_hz: float = 6.0
    tremor_bandwidth_hz: float = 2.0
    drift_std: float = 0.0
    drift_tau_s: float = 10.0
    delay_s: float = 0.0
    dead_band: float = 0.0
    mode_press_per_min: float = 0.0
    abort_press_per_min: float = 0.0
    press_s: float = 0.15
    pause_per_min: float = 0.0
    pause_s: float = 1.0

    def __post_init__(self):
        for key, value in asdict(self).items():
            if key != "name" and not (math.isfinite(value) and value >= 0):
                raise ValueError(f"Impairment.{key} must be finite and >= 0, got {value}")
        if not 0 < self.tremor_hz < 0.5 / PERIOD_S:
            raise ValueError(f"Impairment.tremor_hz must be in (0, {0.5 / PERIOD_S:g}) Hz, got {self.tremor_hz}")
        if self.tremor_rms > 0 and self.tremor_bandwidth_hz <= 0:
            raise ValueError("Impairment.tremor_bandwidth_hz must be > 0 with tremor")
        if self.drift_std > 0 and self.drift_tau_s <= 0:
            raise ValueError("Impairment.drift_tau_s must be > 0 with drift")
        if self.dead_band >= 1:
            raise ValueError(f"Impairment.dead_band must be < 1, got {self.dead_band}")


#: No impairment: the intended command itself (one period late), as the Automaton drives.
NONE = Impairment("none")
#: Moderate. Tremor: 6 Hz, within the 4-12 Hz of pathological tremor (essential tremor 4-12 Hz,
#: parkinsonian 4-6 Hz; Deuschl et al., Mov. Disord. 1998, the MDS consensus on tremor), 2 Hz wide,
#: 0.08 RMS of full deflection: below the joystick's 0.1 dead zone most of the time, its peaks
#: (about 3 RMS) through it. Drift: 0.05 std over 10 s, half the dead zone: a hand that rests
#: slightly off centre. Delay 0.3 s: a healthy simple visual reaction time is about 0.2-0.25 s,
#: slowed in motor impairment. Dead band 0.05: small corrections not made. Unintended presses
#: 1 mode switch and 0.5 aborts per minute, pauses 2 per minute of 1 s mean: chosen, not measured
#: (no published rates for a joystick of this kind), so that a 30 s task meets about one event.
MODERATE = Impairment(
    "moderate",
    tremor_rms=0.08,
    tremor_hz=6.0,
    tremor_bandwidth_hz=2.0,
    drift_std=0.05,
    drift_tau_s=10.0,
    delay_s=0.3,
    dead_band=0.05,
    mode_press_per_min=1.0,
    abort_press_per_min=0.5,
    pause_per_min=2.0,
    pause_s=1.0,
)
#: Severe: 5 Hz tremor of 0.2 RMS (twice the dead zone: always through it), 3 Hz wide; drift 0.15
#: std over 10 s (above the dead zone: the arm creeps when the hand rests); delay 0.6 s (reaction
#: times of 0.5-0.7 s are reported in motor neurone disease and Parkinson's disease); dead band
#: 0.15; 4 mode switches and 2 aborts per minute, pauses 4 per minute of 2 s mean (chosen: several
#: events in every task).
SEVERE = Impairment(
    "severe",
    tremor_rms=0.2,
    tremor_hz=5.0,
    tremor_bandwidth_hz=3.0,
    drift_std=0.15,
    drift_tau_s=10.0,
    delay_s=0.6,
    dead_band=0.15,
    mode_press_per_min=4.0,
    abort_press_per_min=2.0,
    pause_per_min=4.0,
    pause_s=2.0,
)
LEVELS = {level.name: level for level in (NONE, MODERATE, SEVERE)}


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


def _finite(values, size: int) -> np.ndarray:
    values = np.asarray(values, dtype=float).reshape(size)
    return np.where(np.isfinite(values), values, 0.0)


class ImpairedInput(LeafSystem):
    """An intended joystick command through an :class:`Impairment` (docs/design-notes.md).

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
    """

    def __init__(self, impairment: Impairment = NONE, seed: int = 0):
        super().__init__()
        self.impairment, self.seed = impairment, int(seed)
        self._a1, self._a2, self._g = resonator(impairment) if impairment.tremor_rms > 0 else (0.0, 0.0, 0.0)
        self._drift_decay = math.exp(-PERIOD_S / impairment.drift_tau_s) if impairment.drift_std > 0 else 0.0
        self._drift_kick = impairment.drift_std * math.sqrt(1.0 - self._drift_decay**2)
        self._probability = [
            1.0 - math.exp(-rate / 60.0 * PERIOD_S)
            for rate in (impairment.mode_press_per_min, impairment.abort_press_per_min, impairment.pause_per_min)
        ]
        self._n_delay = delay_steps(impairment)
        self._blocks: dict[int, np.ndarray] = {}
        self._axes_in = self.DeclareVectorInputPort("intended_axes", 3)
        self._buttons_in = self.DeclareVectorInputPort("intended_buttons", NUM_BUTTONS)
        self._hand_in = self.DeclareVectorInputPort("intended_hand", 1)
        # Layout: step, tremor x[k] (3), x[k-1] (3), drift (3), mode / abort / pause steps left (3),
        # effort, output (axes 3, buttons 2, hand 1), the delay ring (6 per step).
        initial = np.zeros(self.STATE + 6 * self._n_delay)
        initial[7:10] = impairment.drift_std * self._noise(-1)[3:6]  # the drift's stationary start
        self._index = self.DeclareDiscreteState(initial)
        ticket = {self.discrete_state_ticket(self._index)}
        self.DeclareVectorOutputPort("axes", 3, lambda c, o: o.SetFromVector(self._state(c)[14:17]), prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("buttons", NUM_BUTTONS, lambda c, o: o.SetFromVector(self._state(c)[17:19]), prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("hand", 1, lambda c, o: o.SetFromVector(self._state(c)[19:20]), prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("effort", 1, lambda c, o: o.SetFromVector(self._state(c)[13:14]), prerequisites_of_calc=ticket)
        self.DeclarePeriodicDiscreteUpdateEvent(PERIOD_S, 0.0, self._update)

    STATE = 20

    def _state(self, context: Context) -> np.ndarray:
        return context.get_discrete_state(self._index).get_value()

    def _noise(self, step: int) -> np.ndarray:
        """The random numbers of ``step`` (step -1: the initial drift): a pure function of the seed."""
        block, row = divmod(step + 1, BLOCK)
        if block not in self._blocks:
            if len(self._blocks) > 4:
                self._blocks.clear()
            rng = np.random.default_rng([self.seed, block])
            self._blocks[block] = np.hstack([rng.standard_normal((BLOCK, 6)), rng.random((BLOCK, 3)), rng.exponential(1.0, (BLOCK, 1))])
        return self._blocks[block][row]

    def _update(self, context: Context, discrete_state) -> None:
        s = self._state(context).copy()
        p = self.impairment
        step = int(s[0])
        noise = self._noise(step)
        axes = _finite(self._axes_in.Eval(context), 3)
        axes = np.where(np.abs(axes) < p.dead_band, 0.0, np.clip(axes, -1.0, 1.0))
        buttons = np.clip(_finite(self._buttons_in.Eval(context), NUM_BUTTONS), 0.0, 1.0)
        hand = np.clip(_finite(self._hand_in.Eval(context), 1), 0.0, 1.0)
        intent = np.concatenate([axes, buttons, hand])
        if self._n_delay:
            ring = s[self.STATE :].reshape(self._n_delay, 6)
            slot = step % self._n_delay
            intent, ring[slot] = ring[slot].copy(), intent
            s[self.STATE :] = ring.ravel()
        x_now, x_before = s[1:4].copy(), s[4:7]
        s[1:4] = self._a1 * x_now + self._a2 * x_before + self._g * noise[0:3]
        s[4:7] = x_now
        s[7:10] = self._drift_decay * s[7:10] + self._drift_kick * noise[3:6]
        for i, probability in enumerate(self._probability[:2]):  # unintended presses
            if s[10 + i] > 0:
                s[10 + i] -= 1
            elif noise[6 + i] < probability:
                s[10 + i] = max(int(round(p.press_s / PERIOD_S)), 1)  # steps pressed, this one included
        if s[12] > 0:
            s[12] -= 1
        elif noise[8] < self._probability[2]:
            s[12] = max(int(round(noise[9] * p.pause_s / PERIOD_S)), 1)
        paused = s[12] > 0
        out_axes = np.zeros(3) if paused else np.clip(intent[:3] + p.tremor_rms * s[1:4] + s[7:10], -1.0, 1.0)
        out_buttons = np.zeros(NUM_BUTTONS) if paused else (intent[3:5] >= 0.5).astype(float)
        out_buttons[MODE_SWITCH_BUTTON] = max(out_buttons[MODE_SWITCH_BUTTON], float(s[10] > 0))
        out_buttons[ABORT_BUTTON] = max(out_buttons[ABORT_BUTTON], float(s[11] > 0))
        s[13] += float(np.sum(np.abs(out_axes))) * PERIOD_S
        s[14:17], s[17:19], s[19] = out_axes, out_buttons, float(intent[5] >= 0.5)
        s[0] = step + 1
        discrete_state.get_mutable_vector(self._index).SetFromVector(s)
