"""The controller rollout (sec. VI-D) and its use by the feasibility check: where the kinematic
path passes near an obstacle, the impedance controller's own path decides."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.math import RigidTransform
from rollout_parts import at_default_start, rolled_pose

from sct_drake.experiments.table1 import trial
from sct_drake.planning import PlanningSubsystem
from sct_drake.planning.connect import VERIFY_NEAR_M, Connector
from sct_drake.planning.feasibility import allowed_contacts
from sct_drake.planning.model import PlanningModel
from sct_drake.planning.rollout import ControllerRollout, semi_implicit_step
from sct_drake.scene.scenario import load_scenario
from sct_drake.scene.settings import Tolerances


@pytest.fixture(scope="module")
def mug_table():
    scenario, model, connector, q_full = at_default_start("mug_table")
    return model, connector, ControllerRollout(scenario), q_full


def test_rollout_holding_the_start_pose_stays_at_the_start(mug_table):
    model, connector, rollout, q_full = mug_table
    q_arm, q_hand = connector.arm(), q_full[model.handles.hand_position_indices]
    X = connector.end_effector_pose()
    configurations, (position_error, rotation_error) = rollout.run(X, X, q_arm, q_hand, q_arm)
    assert np.abs(configurations - q_arm).max() < 2e-3
    assert position_error < 1e-3 and rotation_error < 1e-2


def test_a_rollout_at_rest_behind_a_still_goal_ends_before_its_settle_time(mug_table):
    model, connector, rollout, q_full = mug_table
    q_arm, q_hand = connector.arm(), q_full[model.handles.hand_position_indices]
    X = connector.end_effector_pose()
    X_goal = RigidTransform(X.rotation(), X.translation() + [0.05, 0.0, 0.0])
    every = 5
    short, _ = rollout.run(X, X_goal, q_arm, q_hand, q_arm, every=every, settle_s=0.6)
    long, error = rollout.run(X, X_goal, q_arm, q_hand, q_arm, every=every, settle_s=20.0)
    settle_samples = 20.0 / (rollout.law.period * every)
    assert len(long) < len(short) + settle_samples / 2  # it stopped once at rest, long before 20 s
    assert Tolerances().at_goal(*error)


def test_the_stop_callback_ends_the_rollout_at_the_configuration_it_flags(mug_table):
    model, connector, rollout, q_full = mug_table
    q_arm, q_hand = connector.arm(), q_full[model.handles.hand_position_indices]
    X = connector.end_effector_pose()
    X_goal = RigidTransform(X.rotation(), X.translation() + [0.10, 0.0, 0.0])
    seen = []

    def stop(q):
        seen.append(q.copy())
        return len(seen) == 7

    configurations, _ = rollout.run(X, X_goal, q_arm, q_hand, q_arm, stop=stop)
    assert len(configurations) == 7 and np.array_equal(configurations[-1], seen[-1])


def test_a_rollout_until_the_transition_ends_at_the_first_check_after_arrival_within_the_tolerance(mug_table):
    from sct_drake.geometry.interpolation import interpolate_path_arrays
    from sct_drake.geometry.so3 import rotation_angle

    model, connector, rollout, q_full = mug_table
    q_arm, q_hand = connector.arm(), q_full[model.handles.hand_position_indices]
    X = connector.end_effector_pose()
    X_goal = RigidTransform(X.rotation(), X.translation() + [0.10, 0.0, -0.03])
    tolerances, every = Tolerances(), 5
    settled, _ = rollout.run(X, X_goal, q_arm, q_hand, q_arm, every=every, settle_s=4.0)
    early, error = rollout.run(X, X_goal, q_arm, q_hand, q_arm, every=every, settle_s=4.0, until_at_goal=tolerances)
    assert tolerances.at_goal(*error) and len(early) < len(settled)
    np.testing.assert_array_equal(early, settled[: len(early)])  # the same rollout, cut short
    steps = len(
        interpolate_path_arrays(
            X, X_goal, max_linear_speed=rollout.max_linear_speed, max_angular_speed=rollout.max_angular_speed, time_step=rollout.law.period
        )[0]
    )
    arrived = -(-steps // every)  # out[k] follows step k * every - 1: the first with the desired pose at the goal

    def at_goal(q):
        X_q = rolled_pose(rollout, q, q_hand)
        return tolerances.at_goal(float(np.linalg.norm(X_q.translation() - X_goal.translation())), rotation_angle(X_goal.rotation(), X_q.rotation()))

    assert len(early) - 1 >= arrived and at_goal(early[-1])
    assert not any(at_goal(q) for q in early[arrived:-1])  # it ended at the first such check


def test_rollout_follows_a_10_cm_move_to_within_the_transition_tolerances(mug_table):
    model, connector, rollout, q_full = mug_table
    q_arm, q_hand = connector.arm(), q_full[model.handles.hand_position_indices]
    X = connector.end_effector_pose()
    X_goal = RigidTransform(X.rotation(), X.translation() + [0.10, 0.0, -0.03])
    configurations, (position_error, rotation_error) = rollout.run(X, X_goal, q_arm, q_hand, q_arm)
    assert Tolerances().at_goal(position_error, rotation_error)
    X_end = rolled_pose(rollout, configurations[-1], q_hand)
    assert np.linalg.norm(X_end.translation() - X_goal.translation()) == pytest.approx(position_error, abs=1e-9)
    # the EE moves along the path: half way through, it is between start and goal
    X_mid = rolled_pose(rollout, configurations[len(configurations) // 3], q_hand)
    assert X.translation()[0] + 0.01 < X_mid.translation()[0] < X_goal.translation()[0]


def test_rollout_toward_an_unreachable_goal_stops_joints_at_their_limits_and_reports_the_error(mug_table):
    model, connector, rollout, q_full = mug_table
    q_arm, q_hand = connector.arm(), q_full[model.handles.hand_position_indices]
    X = connector.end_effector_pose()
    X_goal = RigidTransform(X.rotation(), X.translation() + [0.9, 0.0, 0.0])  # far beyond the reach
    configurations, (position_error, _) = rollout.run(X, X_goal, q_arm, q_hand, q_arm)
    lower, upper = model.handles.arm_position_limits()
    assert (configurations >= lower - 1e-12).all() and (configurations <= upper + 1e-12).all()
    assert position_error > 0.2


def test_a_path_clear_of_everything_is_not_near_and_the_feasibility_check_rolls_nothing_out(mug_table):
    model, _, _, q_full = mug_table
    connector = Connector(model)
    connector.set_configuration(q_full)
    X = connector.end_effector_pose()
    X_goal = RigidTransform(X.rotation(), X.translation() + [0.0, 0.0, 0.08])  # straight up, away from the table
    result = connector.connect(X, X_goal, connector.arm())
    assert result.success and not connector.passes_near(result.q_path, VERIFY_NEAR_M)
    planner = PlanningSubsystem(load_scenario("mug_table"))
    plan = planner.plan(planner.default_task(), q_full, refine_region=False)
    assert plan.feasibility.feasible
    assert plan.phases_s["feasibility"]["rollout"] == 0.0  # no rollout ran (its seconds are added only when one does)


def test_passes_near_sees_the_upper_arm_by_the_wall_but_not_the_hand_or_the_mount_lever(elbow_by_the_walls):
    _, planner = elbow_by_the_walls
    connector = planner.connector
    connector.set_configuration(planner.model.plant.GetDefaultPositions())
    q = connector.arm()
    assert connector.passes_near([q], 0.02)  # upper arm 5 mm from the torso wall
    assert not connector.passes_near([q], 0.004)  # the IK kept 5 mm of clearance
    good = PlanningSubsystem(load_scenario("mug_table")).connector
    good.set_configuration(good.model.plant.GetDefaultPositions())
    assert not good.passes_near([good.arm()], 0.02)  # only its mount lever (5 mm from the wheel) is that near


@pytest.fixture(scope="module")
def elbow_by_the_walls():
    """The mug sweep's first near-limit trial: the elbow 5 mm from the virtual walls at activation."""
    spec = {s.trial_id: s for s in trial.mug_specs(20)}["near_limit_00"]
    model = PlanningModel(trial._scenario_for(spec))
    _, q_arm = trial._draw_start(spec, model, np.random.default_rng(spec.seed))
    assert q_arm is not None
    return spec, PlanningSubsystem(trial._scenario_for(spec, q_arm))


def test_the_controller_path_catches_the_elbow_grazing_the_walls_that_the_kinematic_path_misses(elbow_by_the_walls):
    _, planner = elbow_by_the_walls
    task = planner.tasks()[planner.default_task()]
    connector = planner.connector
    connector.set_configuration(planner.model.plant.GetDefaultPositions())
    q_activation = connector.arm()
    connector.set_posture(q_activation)
    X_activation = connector.end_effector_pose()
    entry = task.tsr.poses(task.tsr.closest(X_activation))[0]
    allowed = allowed_contacts(connector, task, 0)
    kinematic = connector.connect(X_activation, entry, q_activation, allowed=allowed)
    assert kinematic.success and connector.passes_near(kinematic.q_path, VERIFY_NEAR_M, allowed=allowed)
    verified = connector.verify_on_controller_path(X_activation, entry, q_activation, allowed=allowed)
    assert verified is not None and verified.kind == "collision"
    assert "controller's path" in verified.detail
    assert "virtual_walls::virtual_walls" in verified.bodies
    assert any(body.startswith("edan::edan_link_") for body in verified.bodies)


def test_the_feasibility_check_reports_the_controller_path_collision_at_step_a1(elbow_by_the_walls):
    _, planner = elbow_by_the_walls
    result = planner.plan(planner.default_task(), planner.model.plant.GetDefaultPositions(), refine_region=False).feasibility
    assert not result.feasible and result.failed_step == "A1" and "controller's path" in result.reason.detail


@pytest.mark.slow
def test_mug_trials_ground_truth_elbow_on_the_walls_fails_and_the_good_start_lifts_the_mug():
    specs = {s.trial_id: s for s in trial.mug_specs(20, starts=("good", "near_limit"))}
    bad = trial.run_trial(specs["near_limit_00"])
    assert bad["valid"] and bad["failed"] and bad["predicted_fail"]
    assert "virtual_walls" in bad["ground_truth_reason"] and "edan_link" in bad["ground_truth_reason"]
    good = trial.run_trial(specs["good_00"])
    assert good["valid"] and not good["failed"] and not good["predicted_fail"]
    assert good["states"].endswith("completed")


@st.composite
def _stepped_systems(draw):
    n = draw(st.integers(2, 8))
    entries = st.floats(-1.0, 1.0, allow_nan=False)
    L = np.array(draw(st.lists(entries, min_size=n * n, max_size=n * n))).reshape(n, n)
    A = L @ L.T + 0.1 * np.eye(n)  # a mass matrix plus damping: symmetric positive definite
    rhs = np.array(draw(st.lists(st.floats(-5.0, 5.0, allow_nan=False), min_size=n, max_size=n)))
    lower = -np.ones(n)
    upper = np.ones(n)
    q = np.array(draw(st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=n, max_size=n)))
    return A, rhs, q, lower, upper


@settings(max_examples=200, deadline=None)
@given(_stepped_systems())
def test_a_joint_stop_keeps_every_joint_in_its_limits_and_the_free_joints_on_their_dynamics(system):
    A, rhs, q, lower, upper = system
    period = 0.1
    q_next, v = semi_implicit_step(A, rhs, q, period, lower, upper)
    assert (q_next >= lower).all() and (q_next <= upper).all()
    unconstrained = q + period * np.linalg.solve(A, rhs)
    if ((unconstrained >= lower) & (unconstrained <= upper)).all():
        assert np.allclose(A @ v, rhs) and np.allclose(q_next, unconstrained)
        return
    # the stopped joints are at rest on a limit; the impulse acted on their rows only: the free
    # joints' rows of A v = rhs hold with the stopped joints' landing velocities
    # (a free joint may come to rest off its limits: zero velocity alone does not mark a stop)
    on_limit = np.isclose(q_next, lower) | np.isclose(q_next, upper)
    stopped = (v == 0.0) & on_limit
    assert stopped.any()
    v_landing = v.copy()
    v_landing[stopped] = (q_next[stopped] - q[stopped]) / period
    free = ~stopped
    assert np.allclose((A @ v_landing - rhs)[free], 0.0, atol=1e-7)


def test_a_joint_velocity_driver_gets_the_diff_ik_rollout_and_it_reaches_a_free_goal():
    from sct_drake.planning.rollout import DiffIkRollout, controller_rollout

    scenario, model, connector, q_full = at_default_start("container_shelf_jaco2_velocity")
    rollout = controller_rollout(scenario)
    assert isinstance(rollout, DiffIkRollout)
    assert type(controller_rollout(load_scenario("container_shelf_jaco2"))) is ControllerRollout
    q_arm, q_hand = connector.arm(), q_full[model.handles.hand_position_indices]
    X = connector.end_effector_pose()
    X_goal = RigidTransform(X.rotation(), X.translation() + [0.0, -0.03, 0.04])
    configurations, error = rollout.run(X, X_goal, q_arm, q_hand, q_arm, settle_s=2.0)
    assert Tolerances().at_goal(*error)
    steps = np.abs(np.diff(configurations, axis=0)) / (rollout.law.period * 5)  # every 5 periods
    assert np.all(steps <= rollout.law.max_speeds[None, :] + 1e-9)  # never faster than the law's limits
    assert rolled_pose(rollout, configurations[-1], q_hand).translation() == pytest.approx(X_goal.translation(), abs=5e-3)
