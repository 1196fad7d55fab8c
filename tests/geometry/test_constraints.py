"""Properties of sct_drake.geometry.constraints: the active constraints of an SCT (paper sec. IV-C, Fig. 3)."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydrake.math import RigidTransform, RollPitchYaw
from strategies import PI, SETTINGS, interval, poses

from sct_drake.geometry.constraints import ActiveConstraint, GuidanceConstraint, RegionConstraint
from sct_drake.geometry.interpolation import rotation_angle
from sct_drake.geometry.tsr import TaskSpaceRegion, pose_distance

pose_strategy = poses(1.0)


@st.composite
def bounds_strategy(draw):
    """Bounds whose angle ranges are narrower than a turn and whose pitch stays off +-pi/2.

    Then every rotation has at most one roll-pitch-yaw triple inside the bounds, so the coordinates
    of a pose on the boundary are unambiguous.
    """
    rows = [draw(interval(-0.5, 0.5)) for _ in range(3)]
    rows.append(draw(interval(-3.0, 3.0)))
    rows.append(draw(interval(-(PI / 2 - 0.05), PI / 2 - 0.05)))
    rows.append(draw(interval(-3.0, 3.0)))
    return np.array(rows)


@st.composite
def region_constraint_strategy(draw):
    offsets = draw(st.lists(pose_strategy, min_size=1, max_size=3))
    tsr = TaskSpaceRegion(draw(pose_strategy), draw(bounds_strategy()), offsets)
    return RegionConstraint(tsr, draw(st.integers(0, len(offsets) - 1)))


def on_boundary(constraint, X, tolerance=1e-7):
    b = constraint.coordinates(X)
    bounds = constraint.tsr.bounds
    return bool(np.any(np.abs(b - bounds[:, 0]) <= tolerance) or np.any(np.abs(b - bounds[:, 1]) <= tolerance))


# ---------------------------------------------------------------------------------- RegionConstraint


@SETTINGS
@given(constraint=region_constraint_strategy(), X=pose_strategy)
def test_region_projection_is_contained_and_idempotent(constraint, X):
    projected = constraint.project(X)
    assert constraint.contains(projected, tolerance=1e-7)
    assert constraint.project(projected).IsNearlyEqualTo(projected, 1e-9)


@SETTINGS
@given(constraint=region_constraint_strategy(), fractions=st.lists(st.floats(0, 1), min_size=6, max_size=6))
def test_region_projection_leaves_poses_inside_unchanged(constraint, fractions):
    bounds = constraint.tsr.bounds
    b = bounds[:, 0] + np.array(fractions) * (bounds[:, 1] - bounds[:, 0])
    b = np.clip(b, bounds[:, 0], bounds[:, 1])
    X = constraint.tsr.poses(b)[constraint.via_index]
    assert constraint.contains(X)
    assert constraint.project(X).IsNearlyEqualTo(X, 1e-9)


@SETTINGS
@given(constraint=region_constraint_strategy(), X=pose_strategy)
def test_region_projection_of_a_pose_outside_lies_on_the_boundary(constraint, X):
    if constraint.contains(X):
        return
    projected = constraint.project(X)
    assert on_boundary(constraint, projected)
    # The projection is the per-coordinate clamp of the coordinates (sec. IV-C).
    bounds = constraint.tsr.bounds
    clamped = np.clip(constraint.coordinates(X), bounds[:, 0], bounds[:, 1])
    np.testing.assert_allclose(constraint.projected_coordinates(X), clamped, atol=0)
    assert projected.IsNearlyEqualTo(constraint.tsr.poses(clamped)[constraint.via_index], 1e-9)


def test_region_projection_clamps_each_coordinate_for_a_drawer_handle():
    # Paper eq. (6): along a horizontal handle only y is free, in [-0.2, 0.2].
    tsr = TaskSpaceRegion(RigidTransform([0.6, 0.0, 0.8]), [[0, 0], [-0.2, 0.2], [0, 0], [0, 0], [0, 0], [0, 0]], [RigidTransform([-0.1, 0.0, 0.0])])
    constraint = RegionConstraint(tsr, 0)
    X = RigidTransform(RollPitchYaw(0.3, 0.0, 0.4), [0.45, 0.5, 0.9])
    projected = constraint.project(X)
    np.testing.assert_allclose(projected.translation(), [0.5, 0.2, 0.8], atol=1e-12)
    assert rotation_angle(projected.rotation(), RigidTransform().rotation()) == pytest.approx(0.0, abs=1e-12)
    # Inside along the handle: unchanged.
    inside = RigidTransform([0.5, -0.15, 0.8])
    assert constraint.project(inside).IsNearlyEqualTo(inside, 1e-12)


def test_region_projection_for_a_later_via_point_uses_the_cumulative_offset():
    tsr = TaskSpaceRegion(
        RigidTransform(),
        [[0, 0], [0, 0], [0.0, 0.3], [0, 0], [0, 0], [-PI / 4, PI / 4]],
        [RigidTransform([-0.15, 0.0, 0.0]), RigidTransform([0.1, 0.0, 0.0])],
    )
    constraint = RegionConstraint(tsr, 1)  # e2 sits 0.05 m back along -x of w'
    X = RigidTransform(RollPitchYaw(0.0, 0.0, PI / 2), [0.0, -0.05, 0.5])  # yaw pi/2, too high
    projected = constraint.project(X)
    expected = tsr.poses([0, 0, 0.3, 0, 0, PI / 4])[1]
    assert projected.IsNearlyEqualTo(expected, 1e-12)
    np.testing.assert_allclose(projected.translation(), [-0.05 * math.cos(PI / 4), -0.05 * math.sin(PI / 4), 0.3], atol=1e-12)


def test_region_constraint_rejects_a_via_index_outside_the_chain():
    tsr = TaskSpaceRegion(RigidTransform(), np.zeros((6, 2)), [RigidTransform()])
    with pytest.raises(ValueError, match="via_index"):
        RegionConstraint(tsr, 1)
    with pytest.raises(ValueError, match="via_index"):
        RegionConstraint(tsr, -1)


# ---------------------------------------------------------------------------------- GuidanceConstraint


@SETTINGS
@given(X_start=pose_strategy, X_goal=pose_strategy, X=pose_strategy)
def test_guidance_projection_lies_on_the_segment_and_is_idempotent(X_start, X_goal, X):
    guidance = GuidanceConstraint(X_start, X_goal)
    s = guidance.progress(X)
    assert 0.0 <= s <= 1.0
    projected = guidance.project(X)
    assert projected.IsNearlyEqualTo(guidance.pose_at(s), 1e-12)
    assert guidance.contains(projected, tolerance=1e-7)
    assert guidance.project(projected).IsNearlyEqualTo(projected, 1e-7)


@pytest.mark.slow
@SETTINGS
@given(X_start=pose_strategy, X_goal=pose_strategy, X=pose_strategy)
def test_guidance_projection_is_the_nearest_pose_on_the_segment(X_start, X_goal, X):
    guidance = GuidanceConstraint(X_start, X_goal)
    best = pose_distance(X, guidance.project(X))
    sampled = min(pose_distance(X, guidance.pose_at(s)) for s in np.linspace(0.0, 1.0, 201))
    assert best <= sampled + 1e-9


def test_guidance_progress_for_a_straight_translation():
    guidance = GuidanceConstraint(RigidTransform(), RigidTransform([1.0, 0.0, 0.0]))
    assert guidance.progress(RigidTransform([0.3, 0.5, 0.0])) == pytest.approx(0.3, abs=1e-7)
    assert guidance.progress(RigidTransform([-1.0, 0.0, 0.0])) == 0.0
    assert guidance.progress(RigidTransform([2.0, 0.0, 0.0])) == 1.0
    np.testing.assert_allclose(guidance.project(RigidTransform([0.7, -0.2, 0.4])).translation(), [0.7, 0.0, 0.0], atol=1e-7)


def test_guidance_progress_weighs_rotation_by_the_rotation_weight():
    # Pure rotation by 1 rad about z from start to goal; a query rotated by 0.25 rad is at s = 0.25.
    guidance = GuidanceConstraint(RigidTransform(), RigidTransform(RollPitchYaw(0, 0, 1.0), [0, 0, 0]))
    query = RigidTransform(RollPitchYaw(0, 0, 0.25), [0.0, 0.3, 0.0])
    assert guidance.progress(query) == pytest.approx(0.25, abs=1e-7)


def test_guidance_of_zero_length_is_already_at_the_goal():
    X = RigidTransform(RollPitchYaw(0.1, 0.2, 0.3), [0.1, 0.2, 0.3])
    guidance = GuidanceConstraint(X, X)
    assert guidance.progress(RigidTransform()) == 1.0
    assert guidance.project(RigidTransform()).IsExactlyEqualTo(X)


def test_both_constraints_follow_the_active_constraint_protocol():
    tsr = TaskSpaceRegion(RigidTransform(), np.zeros((6, 2)), [RigidTransform()])
    assert isinstance(RegionConstraint(tsr, 0), ActiveConstraint)
    assert isinstance(GuidanceConstraint(RigidTransform(), RigidTransform([1, 0, 0])), ActiveConstraint)
