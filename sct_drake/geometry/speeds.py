"""The interpolator's speed limits, as data a scenario's ``control.speeds`` fills.

No ``from __future__ import annotations`` here: Drake's YAML loader reads the field types of the
dataclass, which must be types, not strings."""

from dataclasses import dataclass


@dataclass
class SpeedLimits:
    """The interpolator's velocity limits: linear (m/s, a safe speed for an arm beside a person)
    and angular (rad/s)."""

    max_linear_speed: float = 0.1
    max_angular_speed: float = 0.5
