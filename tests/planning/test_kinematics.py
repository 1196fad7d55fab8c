"""The connect step's local IK (``sct_drake.planning.kinematics``) computes exactly what the plain
damped-least-squares formulation computes, and the phase timers add up."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.tree import JacobianWrtVariable

from sct_drake.geometry.so3 import rotation_vector, rotation_vector_into
from sct_drake.planning import kinematics
from sct_drake.planning.connect import Connector
from sct_drake.planning.model import PlanningModel
from sct_drake.planning.phases import PHASES, PhaseTimes, add_phases
from sct_drake.scene.scenario import load_scenario


@pytest.fixture(scope="module")
def mug_table():
    model = PlanningModel(load_scenario("mug_table"))
    connector = Connector(model)
    connector.set_configuration(model.plant.GetDefaultPositions())
    return model, connector


def plain_local_ik(model, q_full, posture, p_target, R_target, q_arm, converged_position, converged_rotation):
    """The IK as first written (np.linalg.solve, np.clip, the gradient spelled out), on its own
    plant context: the reference the fast one must reproduce bit for bit."""
    plant, handles = model.plant, model.handles
    context = plant.CreateDefaultContext()
    frame, world = handles.end_effector_frame, plant.world_frame()
    arm, arm_v = handles.arm_position_indices, handles.arm_velocity_indices
    lower, upper = handles.arm_position_limits()
    margin = kinematics.LIMIT_MARGIN_FRACTION * (upper - lower)
    q_full = np.array(q_full, dtype=float)
    q = np.array(q_arm, dtype=float)
    at_limit = np.zeros(len(arm), dtype=bool)
    for iteration in range(kinematics.MAX_IK_ITERATIONS + 1):
        q_full[arm] = q
        plant.SetPositions(context, q_full)
        X = plant.CalcRelativeTransform(context, world, frame)
        J = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, frame, np.zeros(3), world, world)[:, arm_v]
        error = np.empty(6)
        error[:3] = rotation_vector(R_target, X.rotation().matrix())
        error[3:] = p_target - X.translation()
        rotation_error = math.sqrt(error[:3] @ error[:3])
        position_error = math.sqrt(error[3:] @ error[3:])
        if (position_error < converged_position and rotation_error < converged_rotation) or iteration == kinematics.MAX_IK_ITERATIONS:
            break
        gradient = kinematics.NULL_SPACE_GAIN * (posture - q)
        low = lower + margin - q
        high = q - (upper - margin)
        gradient += kinematics.LIMIT_REPULSION_GAIN * (np.maximum(low, 0.0) - np.maximum(high, 0.0))
        dq = J.T @ np.linalg.solve(J @ J.T + kinematics.DAMPING**2 * np.eye(6), error - J @ gradient)
        dq += gradient
        largest = abs(dq).max()
        if largest > kinematics.MAX_JOINT_STEP:
            dq *= kinematics.MAX_JOINT_STEP / largest
        q += dq
        at_limit = (q <= lower + kinematics.JOINT_LIMIT_MARGIN) | (q >= upper - kinematics.JOINT_LIMIT_MARGIN)
        np.clip(q, lower, upper, out=q)
    return q, position_error, rotation_error, at_limit, J


unit = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(
    start=st.lists(st.floats(0.0, 1.0), min_size=8, max_size=8),
    offset=st.tuples(unit, unit, unit),
    tilt=st.tuples(unit, unit, unit),
    scale=st.sampled_from([0.001, 0.01, 0.05, 0.3]),
)
def test_the_fast_ik_is_the_plain_damped_least_squares_bit_for_bit(mug_table, start, offset, tilt, scale):
    model, connector = mug_table
    kin = connector._kinematics
    lower, upper = kin.lower, kin.upper
    q_start = lower + np.asarray(start) * (upper - lower)  # anywhere in the limits, on them too
    connector.set_posture(kin.centre + 0.1 * (q_start - kin.centre))
    X = connector.end_effector_pose(q_start)
    p_target = X.translation() + scale * np.asarray(offset)
    R_target = X.rotation().matrix() @ RollPitchYaw(scale * np.asarray(tilt)).ToRotationMatrix().matrix()
    kin.cache = None
    fast = kin.solve(p_target, R_target, q_start, 1e-3, 1e-2)
    plain = plain_local_ik(model, kin.q_full, kin.posture, p_target, R_target, q_start, 1e-3, 1e-2)
    for got, want in zip(fast, plain):
        assert np.array_equal(np.asarray(got), np.asarray(want))


def test_the_ik_starting_where_the_last_one_stopped_reuses_its_kinematics_and_gives_the_same_answer(mug_table):
    model, connector = mug_table
    kin = connector._kinematics
    q_start = kin.centre.copy()
    connector.set_posture(q_start)  # not the posture another test left (it decides convergence)
    X = connector.end_effector_pose(q_start)
    target = (X.translation() + [0.02, 0.0, -0.01], X.rotation().matrix())
    kin.cache = None
    first = kin.solve(*target, q_start, 1e-3, 1e-2)
    assert first[1] < 1e-3 and first[2] < 1e-2  # converged: the premise of the second call
    again = kin.solve(*target, first[0], 1e-3, 1e-2)  # converged there: the cached X and J decide, no new FK
    assert again[3].sum() == 0 and again[1] == first[1] and again[2] == first[2]
    np.testing.assert_array_equal(again[0], first[0])
    assert again[4] is first[4]


def test_connect_times_its_ik_and_collision_queries(mug_table):
    model, connector = mug_table
    connector.set_configuration(model.plant.GetDefaultPositions())
    X = connector.end_effector_pose()
    before = connector.times.snapshot()
    result = connector.connect(X, RigidTransform(X.rotation(), X.translation() + [0.0, 0.05, 0.0]), connector.arm())
    spent = connector.times.since(before, total_s=1.0)
    assert result.success
    assert spent["ik"] > 0 and spent["collision"] > 0 and spent["rollout"] == 0 and spent["map"] == 0
    assert spent["other"] == pytest.approx(1.0 - spent["ik"] - spent["collision"])


def test_phase_times_add_up_and_never_report_negative_other():
    times = PhaseTimes()
    snapshot = times.snapshot()
    times.ik += 0.25
    times.rollout += 0.5
    spent = times.since(snapshot, total_s=1.0)
    assert set(spent) == set(PHASES) | {"other"}
    assert spent == {"ik": 0.25, "collision": 0.0, "rollout": 0.5, "map": 0.0, "other": 0.25}
    assert times.since(snapshot, total_s=0.5)["other"] == 0.0
    assert add_phases({"ik": 1.0}, None, {"ik": 2.0, "map": 0.5}) == {"ik": 3.0, "map": 0.5}


rotations = st.tuples(unit, unit, unit).map(lambda v: RollPitchYaw(np.pi * np.asarray(v)).ToRotationMatrix().matrix())


@settings(max_examples=200, deadline=None)
@given(R_a=rotations, R_b=rotations, tiny=st.floats(0.0, 1e-8), near_pi=st.booleans())
def test_the_rotation_vector_written_in_place_is_so3_s_bit_for_bit(R_a, R_b, tiny, near_pi):
    if near_pi:  # about pi (and exactly pi) from R_a, and about nothing: the two special branches
        R_b = R_a @ RollPitchYaw(np.pi - tiny, 0.0, 0.0).ToRotationMatrix().matrix()
    for R_target in (R_b, R_a @ RollPitchYaw(tiny, 0.0, 0.0).ToRotationMatrix().matrix()):
        out = np.full(6, np.nan)
        rotation_vector_into(out, R_target, R_a)
        assert np.array_equal(out[:3], rotation_vector(R_target, R_a)) and np.isnan(out[3:]).all()


def test_a_check_that_trusts_the_ik_s_context_finds_what_a_fresh_check_finds(mug_table):
    model, connector = mug_table
    connector.set_configuration(model.plant.GetDefaultPositions())
    kin = connector._kinematics
    X = connector.end_effector_pose()
    q = connector.arm()
    for step in range(1, 7):  # forward and down, onto the table in front of the mug (the fingers hit it at step 5)
        kin.cache = None
        q, *_, J = kin.solve(X.translation() + np.array([0.2, 0.0, -0.15]) * step / 6, X.rotation().matrix(), q, 1e-3, 1e-2)
        assert kin.context_at_result
        trusted = connector.check_configuration(q, jacobian=J, context_at_q=True)
        connector.set_arm(kin.centre)  # elsewhere, then back by a fresh check
        fresh = connector.check_configuration(q, jacobian=J)
        assert (trusted is None) == (fresh is None)
        if fresh is not None:
            assert (trusted.kind, trusted.detail) == (fresh.kind, fresh.detail)
    assert fresh is not None and fresh.kind == "collision"  # the test reached the table
