"""The parameters of the simulated users' impaired input: p(measured | intended) per interface axis
and button, one factor per impairment type, and the named levels (the combined levels and the
single-type ablation levels).

Each type is a separate factor, off at its neutral value, so that every level is a product of
factors and an ablation switches one on at a time (:data:`TYPES`, :func:`single_type`):

- ``deviation`` (the interface's p(measured | intended) of an axis): the intended deflection ``u``
  arrives along its own direction scaled by ``gain`` with signal-dependent noise
  (``deflection_noise`` x ``|u|``, std) and leaks onto the orthogonal directions (``crosstalk`` x
  ``|u|``, std per orthogonal direction). A hand at rest makes no deviation.
- ``tremor``: band-limited noise at ``tremor_hz`` (3.5-13 Hz), ``tremor_rms`` in joystick units
  (full deflection = 1), on every axis, at rest too.
- ``spasm`` (spasticity-like bursts): onsets at ``spasm_per_min`` (Poisson), each ``spasm_s`` long,
  a deflection of ``spasm_amplitude`` along the intended direction (a random axis at rest).
- ``range`` (reduced range of motion): no axis beyond ``range_max``.
- ``delay``: the intended command arrives ``delay_s`` late (reaction time).
- ``fatigue``: the gain falls by ``fatigue_per_min`` of itself per minute of the trial (not below
  :data:`FATIGUE_FLOOR`).
- ``presses`` (unintended button presses): after an intended mode press a second, unintended one
  with probability ``near_press_p`` (``near_press_gap_s`` after it), and presses out of nowhere at
  ``mode_press_per_min`` (mode switch) and ``abort_press_per_min`` (abort).

Sources. Tremor frequency: pathological tremor lies within 3.5-13 Hz (essential tremor 4-12 Hz,
parkinsonian rest tremor 3.5-7 Hz; Deuschl et al., Mov. Disord. 13 (S3), 1998, the MDS consensus
statement): the levels use 6 Hz and 5 Hz. Reaction delay: a healthy simple visual reaction time
is about 0.2-0.25 s, and slower with motor impairment. Every other number is **chosen**: the
deviation model has the form of the interface deviations that Javaremi & Argall (2020) characterise
for 8 participants with spinal cord injury and of the p(measured | intended) models of Gopinath,
Javaremi & Argall (ICRA 2021), but no value here is fitted to their data; the tremor amplitude in
joystick units, the spasm, range, fatigue and press parameters have no published values for a
joystick of this kind. Where each level's values come from: the comments of the levels below.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

#: The joystick's sampling period (s), the period of :class:`~sct_drake.systems.impairments.ImpairedInput`.
PERIOD_S = 0.01
#: Tremor frequencies allowed (Hz): the band of pathological tremor (Deuschl et al. 1998).
TREMOR_BAND_HZ = (3.5, 13.0)
#: Fatigue never takes the gain below this fraction of its rested value.
FATIGUE_FLOOR = 0.3


@dataclass(frozen=True)
class Impairment:
    """The parameters of the impaired input (module docstring); all neutral by default."""

    name: str = "custom"
    # deviation
    gain: float = 1.0
    deflection_noise: float = 0.0
    crosstalk: float = 0.0
    # tremor
    tremor_rms: float = 0.0
    tremor_hz: float = 6.0
    tremor_bandwidth_hz: float = 2.0
    # spasm
    spasm_per_min: float = 0.0
    spasm_s: float = 0.3
    spasm_amplitude: float = 0.0
    # range
    range_max: float = 1.0
    # delay
    delay_s: float = 0.0
    # fatigue
    fatigue_per_min: float = 0.0
    # presses
    near_press_p: float = 0.0
    near_press_gap_s: float = 0.25
    mode_press_per_min: float = 0.0
    abort_press_per_min: float = 0.0
    press_s: float = 0.1

    def __post_init__(self):
        for key, value in asdict(self).items():
            if key != "name" and not (math.isfinite(value) and value >= 0):
                raise ValueError(f"Impairment.{key} must be finite and >= 0, got {value}")
        if self.tremor_rms > 0 and not TREMOR_BAND_HZ[0] <= self.tremor_hz <= TREMOR_BAND_HZ[1]:
            raise ValueError(f"Impairment.tremor_hz must be in [{TREMOR_BAND_HZ[0]:g}, {TREMOR_BAND_HZ[1]:g}] Hz, got {self.tremor_hz}")
        if self.tremor_rms > 0 and self.tremor_bandwidth_hz <= 0:
            raise ValueError("Impairment.tremor_bandwidth_hz must be > 0 with tremor")
        if not 0 < self.gain <= 1.5:
            raise ValueError(f"Impairment.gain must be in (0, 1.5], got {self.gain}")
        if not 0 < self.range_max <= 1:
            raise ValueError(f"Impairment.range_max must be in (0, 1], got {self.range_max}")
        if self.near_press_p > 1:
            raise ValueError(f"Impairment.near_press_p must be a probability, got {self.near_press_p}")


#: The neutral value of every factor of each type: a type is on when one of its fields differs.
TYPES = {
    "deviation": {"gain": 1.0, "deflection_noise": 0.0, "crosstalk": 0.0},
    "tremor": {"tremor_rms": 0.0},
    "spasm": {"spasm_per_min": 0.0, "spasm_amplitude": 0.0},
    "range": {"range_max": 1.0},
    "delay": {"delay_s": 0.0},
    "fatigue": {"fatigue_per_min": 0.0},
    "presses": {"near_press_p": 0.0, "mode_press_per_min": 0.0, "abort_press_per_min": 0.0},
}

#: No impairment: the intended command itself (one period late).
NONE = Impairment("none")
#: Moderate (all chosen except the tremor band and the delay, see the module docstring).
#: Deviation: 10% less deflection than intended, 10% signal-dependent noise, 10% cross-talk.
#: Tremor 0.05 RMS at 6 Hz (below the joystick's 0.1 dead zone most of the time). Spasms: 1 per
#: minute, 0.3 s, 0.5 deflection. Range: 0.8 of full deflection. Delay 0.3 s. Fatigue: 20% of the
#: gain per minute. Presses: 10% of intended mode presses doubled, 0.5 spurious mode presses and
#: 0.25 aborts per minute.
MODERATE = Impairment(
    "moderate",
    gain=0.9,
    deflection_noise=0.1,
    crosstalk=0.1,
    tremor_rms=0.05,
    tremor_hz=6.0,
    tremor_bandwidth_hz=2.0,
    spasm_per_min=1.0,
    spasm_s=0.3,
    spasm_amplitude=0.5,
    range_max=0.8,
    delay_s=0.3,
    fatigue_per_min=0.2,
    near_press_p=0.1,
    mode_press_per_min=0.5,
    abort_press_per_min=0.25,
)
#: Severe: gain 0.75, noise 0.25, cross-talk 0.25; tremor 0.15 RMS at 5 Hz, 3 Hz wide (through the
#: dead zone); spasms 4 per minute, 0.5 s, 0.8 deflection; range 0.6; delay 0.6 s (reaction times
#: of 0.5-0.7 s are reported in motor neurone and Parkinson's disease); fatigue 40% per minute;
#: 25% doubled mode presses, 2 spurious mode presses and 1 abort per minute (all chosen).
SEVERE = Impairment(
    "severe",
    gain=0.75,
    deflection_noise=0.25,
    crosstalk=0.25,
    tremor_rms=0.15,
    tremor_hz=5.0,
    tremor_bandwidth_hz=3.0,
    spasm_per_min=4.0,
    spasm_s=0.5,
    spasm_amplitude=0.8,
    range_max=0.6,
    delay_s=0.6,
    fatigue_per_min=0.4,
    near_press_p=0.25,
    mode_press_per_min=2.0,
    abort_press_per_min=1.0,
)


def types_on(impairment: Impairment) -> list[str]:
    """The impairment types whose factors differ from neutral."""
    return [kind for kind, neutral in TYPES.items() if any(getattr(impairment, key) != value for key, value in neutral.items())]


def single_type(kind: str, level: Impairment = MODERATE) -> Impairment:
    """``level`` with every type but ``kind`` neutral: the ablation level ``<kind>_<level>``."""
    if kind not in TYPES:
        raise ValueError(f"unknown impairment type '{kind}' (types: {', '.join(TYPES)})")
    neutral = {key: value for other, fields in TYPES.items() if other != kind for key, value in fields.items()}
    return replace(level, name=f"{kind}_{level.name}", **neutral)


#: The named levels: none, the combined levels and one single-type level per type at the moderate values.
LEVELS = {level.name: level for level in (NONE, MODERATE, SEVERE, *(single_type(kind) for kind in TYPES))}
COMBINED = ("none", "moderate", "severe")
ABLATION = tuple(f"{kind}_moderate" for kind in TYPES)
