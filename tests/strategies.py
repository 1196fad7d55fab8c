"""Hypothesis strategies shared by the property tests of the maths (tests/geometry): angles,
positions and poses, bound intervals; and their common settings."""

import math

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from pydrake.math import RigidTransform, RollPitchYaw

PI = math.pi
#: The property tests' settings (the profile conftest.py loads has the same deadline and checks).
SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

rpy_strategy = st.tuples(st.floats(-PI, PI), st.floats(-PI / 2, PI / 2), st.floats(-PI, PI))


def positions(extent: float = 1.0):
    """Points in the cube [-extent, extent]^3."""
    return st.tuples(*(st.floats(-extent, extent) for _ in range(3)))


def poses(extent: float = 1.0):
    """RigidTransforms of any orientation (Drake's roll-pitch-yaw) within the cube of ``extent``."""
    return st.builds(lambda rpy, p: RigidTransform(RollPitchYaw(*rpy), list(p)), rpy_strategy, positions(extent))


def interval(low, high, *, allow_point=True):
    """A strategy for [min, max] with low <= min <= max <= high (sometimes a single point)."""
    values = st.floats(low, high, allow_nan=False, allow_infinity=False)
    pair = st.tuples(values, values).map(lambda ab: (min(ab), max(ab)))
    if allow_point:
        return st.one_of(pair, values.map(lambda v: (v, v)))
    return pair
