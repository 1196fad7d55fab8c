"""The differential-IK law of a joint-velocity arm: it tracks a pose, and every command it gives
keeps the joint position, velocity and acceleration limits."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.math import RigidTransform
from pydrake.multibody.tree import JacobianWrtVariable

from sct_drake.control.diff_ik import POSITION_MARGIN, DiffIkLaw, speed_problem
from sct_drake.scene.drivers import JacoLcm
from sct_drake.scene.plant import make_control_plant
from sct_drake.scene.scenario import load_scenario

CONTROL = make_control_plant(load_scenario("container_shelf_jaco2_velocity"))
LAW = DiffIkLaw.for_driver(CONTROL, JacoLcm())


def _pose(q):
    context = CONTROL.plant.CreateDefaultContext()
    CONTROL.plant.SetPositions(context, q)
    return CONTROL.end_effector_frame.CalcPoseInWorld(context)


def test_integrating_the_laws_velocities_brings_the_tcp_to_a_pose_three_centimetres_away():
    q = CONTROL.plant.GetDefaultPositions().copy()
    arm = LAW.arm_position_indices
    X_start = _pose(q)
    X_goal = RigidTransform(X_start.rotation(), X_start.translation() + [0.02, -0.02, 0.01])
    context, v = LAW.create_context(), np.zeros(LAW.num_joints)
    posture = q[arm].copy()
    for _ in range(300):  # 3 s at 100 Hz
        v = LAW.velocities(context, q, X_goal, posture, v)
        q[arm] += LAW.period * v
    X = _pose(q)
    assert np.linalg.norm(X.translation() - X_goal.translation()) < 1e-3
    assert np.linalg.norm((X.rotation().inverse() @ X_goal.rotation()).ToAngleAxis().angle()) < 1e-2


def test_the_commanded_tcp_speed_is_capped_for_a_far_pose():
    q = CONTROL.plant.GetDefaultPositions().copy()
    X_start = _pose(q)
    X_far = RigidTransform(X_start.rotation(), X_start.translation() + [0.5, 0.0, 0.0])
    context, v = LAW.create_context(), np.zeros(LAW.num_joints)
    for _ in range(100):  # long enough for the acceleration limit to let it reach its speed
        v = LAW.velocities(context, q, X_far, q[LAW.arm_position_indices], v)
    J = CONTROL.plant.CalcJacobianTranslationalVelocity(
        context, JacobianWrtVariable.kV, CONTROL.end_effector_frame, np.zeros(3), CONTROL.plant.world_frame(), CONTROL.plant.world_frame()
    )[:, CONTROL.arm_velocity_indices]
    assert np.linalg.norm(J @ v) < LAW.max_linear_speed * 1.05
    assert np.linalg.norm(J @ v) > 0.5 * LAW.max_linear_speed  # it does move: the cap, not a stall


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-20.0, 20.0), min_size=7, max_size=7),
    st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7),
    st.lists(st.floats(-0.5, 0.5), min_size=7, max_size=7),
)
def test_a_limited_command_keeps_the_speed_acceleration_and_position_limits(v, where, v_last):
    v, where = np.asarray(v), np.asarray(where)
    lower, upper = np.where(np.isfinite(LAW.lower), LAW.lower, -10.0), np.where(np.isfinite(LAW.upper), LAW.upper, 10.0)
    q = 0.5 * (lower + upper) + where * 0.5 * (upper - lower - 2 * POSITION_MARGIN)  # inside the margins
    v_last = np.clip(np.asarray(v_last), -LAW.max_speeds, LAW.max_speeds)
    out = LAW.limited(v, q, v_last)
    assert speed_problem(out, v_last, LAW.max_speeds, LAW.max_joint_acceleration, LAW.period) is None
    q_next = q + LAW.period * out
    inside = (q_next >= lower + POSITION_MARGIN - 1e-9) & (q_next <= upper - POSITION_MARGIN + 1e-9)
    # A joint may pass its margin only where the acceleration limit cannot stop it in time, and then slowing down.
    assert np.all(inside | (np.abs(out) <= np.abs(v_last) + 1e-12))


def test_speed_problem_names_the_limit_a_command_breaks():
    limits = np.array([1.0, 1.0])
    assert speed_problem(np.array([1.2, 0.0]), np.array([1.2, 0.0]), limits, 2.0, 0.01) == "speed"
    assert speed_problem(np.array([0.5, 0.0]), np.array([0.0, 0.0]), limits, 2.0, 0.01) == "acceleration"
    assert speed_problem(np.array([0.01, 0.0]), np.array([0.0, 0.0]), limits, 2.0, 0.01) is None
