"""Properties of SweptRegionConstraint: the region of one via point swept along the offset to the next,
the active constraint of the SCT states that move between via points (paper sec. IV-C, Fig. 3)."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from pydrake.math import RigidTransform, RollPitchYaw

from sct_drake.geometry.constraints import RegionConstraint, SweptRegionConstraint
from sct_drake.geometry.interpolation import slerp_pose
from sct_drake.geometry.tsr import TaskSpaceRegion, pose_distance
from sct_drake.scene import tasks

PI = math.pi
SETTINGS = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])

rpy_strategy = st.tuples(st.floats(-PI, PI), st.floats(-PI / 2, PI / 2), st.floats(-PI, PI))
position_strategy = st.tuples(*(st.floats(-1.0, 1.0) for _ in range(3)))
pose_strategy = st.builds(lambda rpy, p: RigidTransform(RollPitchYaw(*rpy), list(p)), rpy_strategy, position_strategy)
# Via-point offsets like the templates': a few centimetres to decimetres, moderate rotations.
offset_strategy = st.builds(
    lambda rpy, p: RigidTransform(RollPitchYaw(*rpy), list(p)),
    st.tuples(*(st.floats(-0.8, 0.8) for _ in range(3))),
    st.tuples(*(st.floats(-0.2, 0.2) for _ in range(3))),
)


def interval(low, high):
    values = st.floats(low, high, allow_nan=False, allow_infinity=False)
    return st.one_of(st.tuples(values, values).map(lambda ab: (min(ab), max(ab))), values.map(lambda v: (v, v)))


@st.composite
def bounds_strategy(draw):
    """Angle ranges narrower than a turn, pitch off +-pi/2: one roll-pitch-yaw triple per rotation in bounds."""
    rows = [draw(interval(-0.3, 0.3)) for _ in range(3)]
    rows.append(draw(interval(-1.5, 1.5)))
    rows.append(draw(interval(-1.0, 1.0)))
    rows.append(draw(interval(-1.5, 1.5)))
    return np.array(rows)


@st.composite
def swept_strategy(draw, *, same_via=None):
    """A SweptRegionConstraint on a random TSR; ``same_via`` forces to_via == from_via (True) or + 1 (False)."""
    offsets = draw(st.lists(offset_strategy, min_size=2, max_size=3))
    tsr = TaskSpaceRegion(draw(pose_strategy), draw(bounds_strategy()), offsets)
    if same_via is None:
        same_via = draw(st.booleans())
    from_via = draw(st.integers(0, len(offsets) - 1 if same_via else len(offsets) - 2))
    return SweptRegionConstraint(tsr, from_via, from_via if same_via else from_via + 1)


def _query(constraint, fractions, perturbation):
    """A pose near the swept region: an inside pose moved by a random offset (up to 0.3 m, 0.6 rad)."""
    return _inside(constraint, fractions[:6], fractions[6]) @ perturbation


def _inside(constraint, fractions, s):
    tsr = constraint.tsr
    bounds = tsr.bounds
    b = np.clip(bounds[:, 0] + np.asarray(fractions) * (bounds[:, 1] - bounds[:, 0]), bounds[:, 0], bounds[:, 1])
    step = slerp_pose(RigidTransform(), tsr.offsets[constraint.to_via] if constraint.to_via != constraint.from_via else RigidTransform(), s)
    return tsr.poses(b)[constraint.from_via] @ step


fractions_strategy = st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7)
perturbation_strategy = st.builds(
    lambda rpy, p: RigidTransform(RollPitchYaw(*rpy), list(p)),
    st.tuples(*(st.floats(-0.6, 0.6) for _ in range(3))),
    st.tuples(*(st.floats(-0.3, 0.3) for _ in range(3))),
)


def _mug_pre_grasp():
    """The pre_grasp state of the mug template (entry -> pre_grasp), placed at a mug."""
    tsr = tasks.template("mug").tsr(RigidTransform([1.0, -0.4, 0.72]))
    return SweptRegionConstraint(tsr, 0, 1)


@SETTINGS
@given(constraint=swept_strategy(), fractions=fractions_strategy, perturbation=perturbation_strategy)
def test_projection_is_idempotent(constraint, fractions, perturbation):
    projected = constraint.project(_query(constraint, fractions, perturbation))
    assert pose_distance(constraint.project(projected), projected) <= 1e-7


@SETTINGS
@given(constraint=swept_strategy(), fractions=fractions_strategy, perturbation=perturbation_strategy)
def test_projection_is_contained(constraint, fractions, perturbation):
    projected = constraint.project(_query(constraint, fractions, perturbation))
    assert constraint.contains(projected, tolerance=1e-7)


@SETTINGS
@given(constraint=swept_strategy(), fractions=fractions_strategy, perturbation=perturbation_strategy)
def test_projection_is_no_farther_than_the_region_poses_at_the_sampled_progress(constraint, fractions, perturbation):
    # The projection is at least as near X as the allowed pose nearest X at each of 21 progress values.
    X = _query(constraint, fractions, perturbation)
    best = pose_distance(X, constraint.project(X))
    region = RegionConstraint(constraint.tsr, constraint.from_via)
    offset = constraint.tsr.offsets[constraint.to_via] if constraint.to_via != constraint.from_via else RigidTransform()
    for s in np.linspace(0.0, 1.0, 21):
        step = slerp_pose(RigidTransform(), offset, s)
        candidate = region.project(X @ step.inverse()) @ step
        assert best <= pose_distance(X, candidate) + 1e-7


@SETTINGS
@given(constraint=swept_strategy(), fractions=fractions_strategy)
def test_poses_inside_move_by_less_than_a_micrometre(constraint, fractions):
    X = _inside(constraint, fractions[:6], fractions[6])
    assert pose_distance(constraint.project(X), X) <= 1e-6
    assert constraint.contains(X, tolerance=1e-6)


@SETTINGS
@given(constraint=swept_strategy(), fractions=fractions_strategy)
@example(constraint=_mug_pre_grasp(), fractions=[0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.37])
def test_poses_inside_come_back_unchanged(constraint, fractions):
    X = _inside(constraint, fractions[:6], fractions[6])
    assert constraint.contains(X)
    assert constraint.project(X).IsNearlyEqualTo(X, 1e-9)


@SETTINGS
@given(constraint=swept_strategy(), fractions=fractions_strategy)
def test_the_via_poses_at_both_ends_are_allowed_unchanged(constraint, fractions):
    tsr = constraint.tsr
    bounds = tsr.bounds
    b = np.clip(bounds[:, 0] + np.asarray(fractions[:6]) * (bounds[:, 1] - bounds[:, 0]), bounds[:, 0], bounds[:, 1])
    poses = tsr.poses(b)
    for via in (constraint.from_via, constraint.to_via):
        assert constraint.contains(poses[via])
        assert constraint.project(poses[via]).IsNearlyEqualTo(poses[via], 1e-9)


@SETTINGS
@given(constraint=swept_strategy(same_via=True), X=pose_strategy)
def test_with_to_via_equal_to_from_via_it_is_the_region_constraint(constraint, X):
    region = RegionConstraint(constraint.tsr, constraint.from_via)
    assert constraint.project(X).IsNearlyEqualTo(region.project(X), 1e-9)
    assert constraint.contains(X) == region.contains(X)
    np.testing.assert_allclose(constraint.projected_coordinates(X), region.projected_coordinates(X), atol=1e-12)
    assert constraint.progress(X) == 0.0


def test_mug_pre_grasp_state_lets_the_hand_advance_along_the_offset_but_not_sideways():
    constraint = _mug_pre_grasp()
    tsr = constraint.tsr
    b = np.array([0.0, 0.0, 0.05, 0.0, 0.0, 0.3])
    entry, pre_grasp = tsr.poses(b)[:2]
    # Halfway along the 7 cm approach: allowed, progress 0.5.
    halfway = entry @ RigidTransform([0.0, 0.0, 0.035])
    assert pose_distance(constraint.project(halfway), halfway) <= 1e-6
    assert constraint.progress(halfway) == pytest.approx(0.5, abs=1e-4)
    # 5 cm up (EE y is up) from z = 0.05 leaves the height range [0.035, 0.065]: clamped to z_max.
    above = halfway @ RigidTransform([0.0, 0.05, 0.0])
    projected = constraint.project(above)
    np.testing.assert_allclose(projected.translation(), halfway.translation() + [0.0, 0.0, 0.015], atol=1e-6)
    assert constraint.projected_coordinates(above)[2] == pytest.approx(0.065)
    # Beyond pre_grasp it stops at pre_grasp.
    beyond = pre_grasp @ RigidTransform([0.0, 0.0, 0.05])
    assert constraint.progress(beyond) == 1.0
    np.testing.assert_allclose(constraint.project(beyond).translation(), pre_grasp.translation(), atol=1e-6)


def test_to_via_must_be_from_via_or_the_next_one():
    tsr = tasks.template("mug").tsr(RigidTransform())
    with pytest.raises(ValueError, match="to_via"):
        SweptRegionConstraint(tsr, 0, 2)
    with pytest.raises(ValueError, match="to_via"):
        SweptRegionConstraint(tsr, 3, 4)


def test_a_pose_inside_in_a_narrow_basin_of_the_progress_search_is_found():
    # Found by hypothesis: the distance over s has a local minimum near s = 0.49 and the pose's
    # own s = 0.625 in a basin between two of the (then 11) progress samples.
    offsets = [
        RigidTransform(RollPitchYaw(0.5625, 0.0, 0.0), [0.0, 0.046875, 0.0]),
        RigidTransform(RollPitchYaw(-0.4375, -0.25, 0.5), [0.109375, 0.0, -0.03125]),
        RigidTransform(RollPitchYaw(0.78125, 0.5, -0.75), [0.0, 0.1875, -0.078125]),
    ]
    bounds = [[0.0, 0.25], [0.0, 0.25], [0.0, 0.0], [0.0, 0.8125], [0.25, 1.0], [0.0, 1.0]]
    constraint = SweptRegionConstraint(TaskSpaceRegion(RigidTransform(), bounds, offsets), 1, 2)
    X = _inside(constraint, [1.0, 0.0, 0.0, 0.8125, 0.0, 0.0], 0.625)
    assert constraint.contains(X)
    assert constraint.project(X).IsNearlyEqualTo(X, 1e-9)
