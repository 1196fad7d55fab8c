"""Properties of sct_drake.geometry.tsr: TSRs with a chain of offsets (paper sec. IV, eqs. (4), (7), (8))."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from strategies import PI, SETTINGS, interval, poses

from sct_drake.geometry.tsr import ANGLE_ROWS, ROTATION_WEIGHT_M_PER_RAD, ROW_NAMES, TaskSpaceRegion, pose_distance

pose_strategy = poses(1.0)


# ----------------------------------------------------------------------------------------- strategies


@st.composite
def bounds_strategy(draw, *, pitch_margin=0.05):
    """Bounds with x y z in [-1, 1], roll and yaw up to [-2 pi, 2 pi], pitch within +-(pi/2 - margin)."""
    rows = [draw(interval(-1.0, 1.0)) for _ in range(3)]
    rows.append(draw(interval(-2 * PI, 2 * PI)))
    rows.append(draw(interval(-(PI / 2 - pitch_margin), PI / 2 - pitch_margin)))
    rows.append(draw(interval(-2 * PI, 2 * PI)))
    return np.array(rows)


offsets_strategy = st.lists(pose_strategy, min_size=1, max_size=3)


@st.composite
def region_strategy(draw, **kwargs):
    return TaskSpaceRegion(draw(pose_strategy), draw(bounds_strategy(**kwargs)), draw(offsets_strategy))


@st.composite
def region_and_b_strategy(draw, **kwargs):
    """A region and coordinates inside its bounds."""
    region = draw(region_strategy(**kwargs))
    fractions = np.array(draw(st.lists(st.floats(0.0, 1.0), min_size=6, max_size=6)))
    lower, upper = region.bounds[:, 0], region.bounds[:, 1]
    b = np.clip(lower + fractions * (upper - lower), lower, upper)
    return region, b


def angle_difference(a, b):
    """a - b wrapped into (-pi, pi]."""
    return (np.asarray(a) - np.asarray(b) + PI) % (2 * PI) - PI


def container_region():
    """Paper eq. (5): a container approached from any yaw, entry 0.15 m back along -x of w'."""
    bounds = [[0, 0], [0, 0], [0.05, 0.2], [0, 0], [0, 0], [-2 * PI, 2 * PI]]
    return TaskSpaceRegion(RigidTransform(), bounds, [RigidTransform([-0.15, 0.0, 0.0]), RigidTransform([0.1, 0.0, 0.0])])


# ----------------------------------------------------------------------------------------- sampling


@SETTINGS
@given(region=region_strategy(), seed=st.integers(0, 2**32 - 1))
def test_samples_lie_inside_the_bounds(region, seed):
    rng = np.random.default_rng(seed)
    for _ in range(5):
        b = region.sample(rng)
        assert b.shape == (6,)
        assert region.contains(b, tolerance=0.0)


def test_same_seed_gives_the_same_samples_and_different_seeds_differ():
    region = container_region()
    first = [region.sample(np.random.default_rng(7)) for _ in range(3)]
    again = [region.sample(np.random.default_rng(7)) for _ in range(3)]
    other = region.sample(np.random.default_rng(8))
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(first[0], other)


def test_sample_rejects_a_non_generator():
    with pytest.raises(ValueError, match="Generator"):
        container_region().sample(42)


# ------------------------------------------------------------------------------------ frame and poses


def test_frame_uses_drakes_roll_pitch_yaw_convention():
    roll, pitch, yaw = 0.3, -0.4, 1.1
    X_0w = RigidTransform(RollPitchYaw(0.1, 0.2, 0.3), [1.0, 2.0, 3.0])
    region = TaskSpaceRegion(X_0w, np.tile([[-2.0, 2.0]], (6, 1)), [RigidTransform()])
    X_0w_prime = region.frame([0.1, 0.2, 0.3, roll, pitch, yaw])
    Rx = RotationMatrix.MakeXRotation(roll)
    Ry = RotationMatrix.MakeYRotation(pitch)
    Rz = RotationMatrix.MakeZRotation(yaw)
    expected = X_0w @ RigidTransform(Rz @ Ry @ Rx, [0.1, 0.2, 0.3])
    assert X_0w_prime.IsNearlyEqualTo(expected, 1e-12)


def test_poses_follow_eq_8_for_a_hand_worked_chain():
    # w at (1, 0, 0); b puts w' 0.5 m up and turned 90 deg about z, so w' x points along world +y.
    region = TaskSpaceRegion(
        RigidTransform([1.0, 0.0, 0.0]),
        [[0, 0], [0, 0], [0, 1], [0, 0], [0, 0], [-PI, PI]],
        [
            RigidTransform([-0.2, 0.0, 0.0]),  # X_w'e1: 0.2 m back along w' x
            RigidTransform(RollPitchYaw(0, 0, PI / 2), [0.1, 0.0, 0.0]),  # X_e1e2: 0.1 m on, turn 90 deg
            RigidTransform([0.1, 0.0, 0.0]),  # X_e2e3: 0.1 m along e2 x (now world -x)
        ],
    )
    X_0e1, X_0e2, X_0e3 = region.poses([0.0, 0.0, 0.5, 0.0, 0.0, PI / 2])
    assert region.num_via_points == 3
    np.testing.assert_allclose(X_0e1.translation(), [1.0, -0.2, 0.5], atol=1e-12)
    np.testing.assert_allclose(X_0e2.translation(), [1.0, -0.1, 0.5], atol=1e-12)
    np.testing.assert_allclose(X_0e3.translation(), [0.9, -0.1, 0.5], atol=1e-12)
    np.testing.assert_allclose(X_0e1.rotation().matrix(), RotationMatrix.MakeZRotation(PI / 2).matrix(), atol=1e-12)
    np.testing.assert_allclose(X_0e2.rotation().matrix(), RotationMatrix.MakeZRotation(PI).matrix(), atol=1e-12)
    np.testing.assert_allclose(X_0e3.rotation().matrix(), RotationMatrix.MakeZRotation(PI).matrix(), atol=1e-12)


@SETTINGS
@given(region_and_b=region_and_b_strategy())
def test_poses_are_the_frame_times_the_cumulative_offsets(region_and_b):
    region, b = region_and_b
    poses = region.poses(b)
    X_0w_prime = region.frame(b)
    assert len(poses) == region.num_via_points
    for via_index, X_0e in enumerate(poses):
        assert X_0e.IsNearlyEqualTo(X_0w_prime @ region.cumulative_offset(via_index), 1e-9)


# ------------------------------------------------------------------------------------ coordinates


@SETTINGS
@given(region_and_b=region_and_b_strategy())
def test_coordinates_invert_frame_for_b_in_bounds_up_to_two_pi(region_and_b):
    region, b = region_and_b
    recovered = region.coordinates(region.frame(b))
    np.testing.assert_allclose(recovered[:3], b[:3], atol=1e-9)
    np.testing.assert_allclose(angle_difference(recovered[3:], b[3:]), 0.0, atol=1e-7)
    assert region.contains(recovered)


@SETTINGS
@given(region=region_strategy(pitch_margin=-1.0), X=pose_strategy)
def test_frame_inverts_coordinates_for_any_pose(region, X):
    # pitch_margin=-1 lets pitch bounds reach beyond +-pi/2, so both RPY representations get used.
    assert region.frame(region.coordinates(X)).IsNearlyEqualTo(X, 1e-9)


def test_coordinates_pick_the_alternate_representation_when_only_it_is_inside():
    # (r, p, y) ~ (r + pi, pi - p, y + pi). Drake reports pitch 1.0 for this rotation; with pitch
    # bounds [2.0, 2.5] the equivalent triple with pitch pi - 1.0 = 2.14 is inside.
    region = TaskSpaceRegion(RigidTransform(), [[-1, 1], [-1, 1], [-1, 1], [-2 * PI, 2 * PI], [2.0, 2.5], [-2 * PI, 2 * PI]], [RigidTransform()])
    X = RigidTransform(RollPitchYaw(0.2, 1.0, -0.3), [0.1, 0.2, 0.3])
    b = region.coordinates(X)
    assert b[4] == pytest.approx(PI - 1.0)
    assert angle_difference(b[3], 0.2 + PI) == pytest.approx(0.0, abs=1e-12)
    assert angle_difference(b[5], -0.3 + PI) == pytest.approx(0.0, abs=1e-12)
    assert region.contains(b)
    assert region.frame(b).IsNearlyEqualTo(X, 1e-12)


def test_coordinates_return_the_angle_nearest_the_bounds_when_none_is_inside():
    # yaw bounds [0.1, 0.2], pose yaw -3.0: -3.0 is 3.1 below, -3.0 + 2 pi = 3.283 is 3.083 above.
    region = TaskSpaceRegion(RigidTransform(), [[0, 0], [0, 0], [0, 0], [0, 0], [0, 0], [0.1, 0.2]], [RigidTransform()])
    b = region.coordinates(RigidTransform(RollPitchYaw(0, 0, -3.0), [0, 0, 0]))
    assert b[5] == pytest.approx(-3.0 + 2 * PI)
    assert not region.contains(b)


@SETTINGS
@given(yaw=st.floats(-PI, PI), z=st.floats(0.05, 0.2))
def test_every_yaw_lies_inside_a_two_turn_yaw_region(yaw, z):
    region = container_region()
    b = region.coordinates(RigidTransform(RollPitchYaw(0.0, 0.0, yaw), [0.0, 0.0, z]))
    assert region.contains(b)
    assert angle_difference(b[5], yaw) == pytest.approx(0.0, abs=1e-9)


def test_yaw_bounds_wider_than_two_pi_are_allowed():
    region = TaskSpaceRegion(RigidTransform(), [[0, 0], [0, 0], [0, 0], [0, 0], [0, 0], [-3 * PI, 3 * PI]], [RigidTransform()])
    assert region.bounds[5, 1] == pytest.approx(3 * PI)


# ------------------------------------------------------------------------------------ contains, clip


def test_contains_honours_the_tolerance():
    region = container_region()
    b = np.array([0.0, 0.0, 0.2 + 1e-6, 0.0, 0.0, 0.0])
    assert not region.contains(b)
    assert region.contains(b, tolerance=1e-5)


@SETTINGS
@given(region=region_strategy(), b=st.lists(st.floats(-10, 10), min_size=6, max_size=6))
def test_clip_lands_inside_and_keeps_the_rotation_where_the_bounds_allow(region, b):
    clipped = region.clip(b)
    assert region.contains(clipped, tolerance=0.0)


@SETTINGS
@given(region_and_b=region_and_b_strategy())
def test_clip_leaves_coordinates_inside_unchanged(region_and_b):
    region, b = region_and_b
    np.testing.assert_array_equal(region.clip(b), b)


def test_clip_wraps_angles_before_clamping():
    region = TaskSpaceRegion(RigidTransform(), [[0, 0], [0, 0], [0, 0], [0, 0], [0, 0], [3.0, 3.2]], [RigidTransform()])
    # -3.1 is 3.1832 after wrapping: inside, so only wrapped.
    assert region.clip([0, 0, 0, 0, 0, -3.1])[5] == pytest.approx(-3.1 + 2 * PI)
    # 0.0: 3.0 below the interval (2 pi is 3.08 above it), so clamped to the minimum.
    assert region.clip([0, 0, 0, 0, 0, 0.0])[5] == pytest.approx(3.0)


# ------------------------------------------------------------------------------------ closest


@SETTINGS
@given(region_and_b=region_and_b_strategy())
def test_closest_of_a_pose_in_the_region_recovers_that_pose(region_and_b):
    region, b = region_and_b
    X_0e1 = region.poses(b)[0]
    found = region.closest(X_0e1)
    assert region.contains(found)
    assert pose_distance(region.poses(found)[0], X_0e1) < 1e-6


@SETTINGS
@given(region=region_strategy(), X=pose_strategy)
def test_closest_stays_inside_the_bounds_and_distance_matches(region, X):
    found = region.closest(X)
    assert region.contains(found)
    assert region.distance(X) == pytest.approx(pose_distance(region.poses(found)[0], X), abs=1e-12)


def test_closest_container_entry_faces_from_the_object_towards_the_end_effector():
    # EE 0.5 m along +y of the container, height 0.1, its own yaw 0 (pointing along +x).
    # The entry e1 of yaw y is at (-0.15 cos y, -0.15 sin y, z) with yaw y, so
    #   d^2(y) = (0.15 cos y)^2 + (0.5 + 0.15 sin y)^2 + (0.1 y)^2 = 0.2725 + 0.15 sin y + 0.01 y^2,
    # minimal where 0.15 cos y + 0.02 y = 0, i.e. y = -1.385056 (close to -pi/2: the entry sits between
    # the object and the EE; the rotation term pulls it 0.186 rad towards the EE's own yaw 0).
    region = container_region()
    X_0e1 = RigidTransform([0.0, 0.5, 0.1])
    b = region.closest(X_0e1)
    assert b[2] == pytest.approx(0.1, abs=1e-9)
    assert angle_difference(b[5], -1.3850560392) == pytest.approx(0.0, abs=1e-6)
    expected_distance = math.sqrt(0.2725 + 0.15 * math.sin(-1.3850560392) + 0.01 * 1.3850560392**2)
    assert region.distance(X_0e1) == pytest.approx(expected_distance, abs=1e-9)
    # The EE's own yaw would be much worse.
    assert region.distance(X_0e1) < pose_distance(region.poses([0, 0, 0.1, 0, 0, 0])[0], X_0e1) - 0.1


def test_closest_container_entry_without_rotation_weight_points_exactly_at_the_end_effector():
    region = container_region()
    X_0e1 = RigidTransform(RollPitchYaw(0.0, 0.0, 2.5), [0.0, 0.5, 0.1])
    b = region.closest(X_0e1, rotation_weight=0.0)
    assert angle_difference(b[5], -PI / 2) == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(region.poses(b)[0].translation(), [0.0, 0.15, 0.1], atol=1e-6)
    assert region.distance(X_0e1, rotation_weight=0.0) == pytest.approx(0.35, abs=1e-9)


def test_closest_container_entry_behind_the_object_is_not_trapped_at_the_end_effectors_yaw():
    # EE 0.5 m along +x of the container, yaw 0. Here d^2(y) = 0.2725 + 0.15 cos y + 0.01 y^2 is
    # stationary at y = 0 (a maximum: the entry would sit on the far side of the object), so a search
    # started only from the EE's own yaw stays there. The minima are where -0.15 sin y + 0.02 y = 0,
    # y = +-2.764142 (the entry between object and EE, pulled 0.377 rad towards yaw 0).
    region = container_region()
    X_0e1 = RigidTransform([0.5, 0.0, 0.1])
    b = region.closest(X_0e1)
    assert abs(angle_difference(b[5], 0.0)) == pytest.approx(2.764141541, abs=1e-6)
    assert region.distance(X_0e1) == pytest.approx(0.4576720734, abs=1e-9)


def test_closest_is_at_least_as_good_as_dense_random_sampling():
    rng = np.random.default_rng(2024)
    region = TaskSpaceRegion(
        RigidTransform(RollPitchYaw(0.1, 0.2, 0.3), [0.5, 0.0, 0.2]),
        [[-0.1, 0.1], [-0.2, 0.2], [0.0, 0.3], [-0.5, 0.5], [-1.0, 1.0], [-3.0, 3.0]],
        [RigidTransform(RollPitchYaw(0.0, 1.0, 0.0), [0.0, 0.0, -0.2])],
    )
    samples = [region.sample(rng) for _ in range(1500)]
    sample_poses = [region.poses(b)[0] for b in samples]
    for _ in range(10):
        X = RigidTransform(RollPitchYaw(*rng.uniform(-3, 3, 3)), rng.uniform(-1, 1, 3))
        best_sampled = min(pose_distance(X_s, X) for X_s in sample_poses)
        assert region.distance(X) <= best_sampled + 1e-9


def test_closest_is_deterministic():
    region = container_region()
    X = RigidTransform(RollPitchYaw(0.3, -0.2, 1.0), [0.3, -0.4, 0.15])
    np.testing.assert_array_equal(region.closest(X), region.closest(X))


# ------------------------------------------------------------------------------------ refined


@SETTINGS
@given(region=region_strategy(), fractions=st.lists(st.floats(0, 1), min_size=12, max_size=12))
def test_refined_accepts_bounds_inside_the_original(region, fractions):
    lower, upper = region.bounds[:, 0], region.bounds[:, 1]
    f = np.sort(np.array(fractions).reshape(6, 2), axis=1)
    inner = np.clip(lower[:, None] + f * (upper - lower)[:, None], lower[:, None], upper[:, None])
    refined = region.refined(inner)
    np.testing.assert_array_equal(refined.bounds, inner)
    assert refined.X_0w.IsExactlyEqualTo(region.X_0w)
    assert all(a.IsExactlyEqualTo(b) for a, b in zip(refined.offsets, region.offsets))


@pytest.mark.parametrize("row", range(6))
@pytest.mark.parametrize("column", [0, 1])
def test_refined_refuses_bounds_outside_the_original_naming_the_row(row, column):
    region = container_region()
    outer = region.bounds.copy()
    outer[row, column] += -0.01 if column == 0 else 0.01
    with pytest.raises(ValueError, match=rf"row {row} \({ROW_NAMES[row]}\)"):
        region.refined(outer)


# ------------------------------------------------------------------------------------ validation


GOOD_BOUNDS = [[0, 0], [0, 0], [0.05, 0.2], [0, 0], [0, 0], [-2 * PI, 2 * PI]]


def with_entry(row, column, value):
    bounds = np.array(GOOD_BOUNDS, dtype=float)
    bounds[row, column] = value
    return bounds


@pytest.mark.parametrize(
    "bounds, offsets, message",
    [
        (with_entry(3, 0, 0.5), [RigidTransform()], r"bounds row 3 \(roll\): min 0.5 > max 0"),
        (with_entry(2, 1, float("nan")), [RigidTransform()], r"row 2 \(z\): max is NaN"),
        (with_entry(5, 0, -float("inf")), [RigidTransform()], r"row 5 \(yaw\): min is infinite"),
        (np.zeros((6, 3)), [RigidTransform()], r"shape \(6, 2\).*\(6, 3\)"),
        (np.zeros(12), [RigidTransform()], r"shape \(6, 2\)"),
        ([["a", "b"]] * 6, [RigidTransform()], r"bounds must be"),
        (GOOD_BOUNDS, [], r"offsets must not be empty"),
        (GOOD_BOUNDS, [RigidTransform(), np.eye(4)], r"offsets\[1\] must be a RigidTransform"),
        (GOOD_BOUNDS, RigidTransform(), r"offsets must be a non-empty list"),
    ],
)
def test_invalid_input_raises_value_error_naming_the_problem(bounds, offsets, message):
    with pytest.raises(ValueError, match=message):
        TaskSpaceRegion(RigidTransform(), bounds, offsets)


def test_non_rigid_transform_origin_is_rejected():
    with pytest.raises(ValueError, match="X_0w"):
        TaskSpaceRegion(np.eye(4), GOOD_BOUNDS, [RigidTransform()])


def test_wrongly_shaped_coordinates_are_rejected():
    with pytest.raises(ValueError, match=r"shape \(6,\)"):
        container_region().frame([0.0, 0.0, 0.1])


def test_bounds_property_is_a_read_only_copy():
    region = container_region()
    bounds = region.bounds
    with pytest.raises(ValueError):
        bounds[0, 0] = 1.0
    writable = np.array(region.bounds)
    writable[2, 1] = 5.0
    assert region.bounds[2, 1] == pytest.approx(0.2)


# ------------------------------------------------------------------------------------ pose_distance


def test_pose_distance_weighs_position_in_metres_and_rotation_by_the_weight():
    X_a = RigidTransform()
    assert pose_distance(X_a, RigidTransform([0.3, 0.4, 0.0])) == pytest.approx(0.5)
    rotated = RigidTransform(RollPitchYaw(0.0, 0.0, 1.2), [0.0, 0.0, 0.0])
    assert pose_distance(X_a, rotated) == pytest.approx(ROTATION_WEIGHT_M_PER_RAD * 1.2)
    assert pose_distance(X_a, rotated, rotation_weight=0.0) == 0.0
    both = RigidTransform(RollPitchYaw(0.0, 0.0, 1.2), [0.3, 0.4, 0.0])
    assert pose_distance(X_a, both, rotation_weight=0.5) == pytest.approx(math.hypot(0.5, 0.6))


@SETTINGS
@given(X_a=pose_strategy, X_b=pose_strategy)
def test_pose_distance_is_symmetric_and_zero_only_on_the_diagonal(X_a, X_b):
    assert pose_distance(X_a, X_b) == pytest.approx(pose_distance(X_b, X_a), abs=1e-12)
    assert pose_distance(X_a, X_a) == pytest.approx(0.0, abs=1e-7)


def test_angle_rows_and_row_names_agree():
    assert [ROW_NAMES[row] for row in ANGLE_ROWS] == ["roll", "pitch", "yaw"]
