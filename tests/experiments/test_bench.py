"""``sct-drake bench`` (Table II): the JSON shape, the draws of sec. VI-C, the Drake baseline (its
stopping rule and checks, those of our connect)."""

import contextlib
import io
import json
import subprocess
import sys

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from sct_drake import cli
from sct_drake.apps import bench_command
from sct_drake.experiments import statistics
from sct_drake.experiments.table2 import baseline as baseline_module
from sct_drake.experiments.table2 import bench
from sct_drake.experiments.table2.baseline import DrakeBaselineConnector
from sct_drake.experiments.table2.bench import PULL_BACK_M, STEPS, TASKS, TaskBench
from sct_drake.geometry.so3 import rotation_angle
from sct_drake.scene.settings import Tolerances


@pytest.fixture(scope="module")
def small_report():
    """``sct-drake bench --trials 2 --tasks mug --json``, run once for the module."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = cli.main(["bench", "--trials", "2", "--tasks", "mug", "--json"])
    assert status == 0
    return json.loads(out.getvalue()), err.getvalue()


@pytest.fixture(scope="module")
def mug_bench():
    return TaskBench(TASKS["mug"])


def test_small_run_has_the_json_shape_of_the_contract(small_report):
    report, log = small_report
    assert set(report) == {"mug", "baseline", "draws", "settings"}
    assert set(report["mug"]) == set(STEPS)
    for step, cell in report["mug"].items():
        assert {"mean_s", "std_s", "median_s", "n"} <= set(cell), step
        assert cell["n"] == 2 and not cell["short"], step
        assert cell["mean_s"] > 0 and cell["median_s"] > 0 and cell["min_s"] > 0 and cell["std_s"] >= 0, step
        assert cell["min_s"] <= cell["median_s"] <= cell["max_s"], step
        assert cell["min_s"] <= cell["mean_s"] <= cell["max_s"], step
    # A1-B4 includes A1-A2 and B3-B4 of the same trials.
    feasible = report["mug"]["A1-B4 (feasible)"]
    assert feasible["a1_a2_median_s"] < feasible["median_s"] and feasible["b3_b4_median_s"] < feasible["median_s"]
    infeasible = report["mug"]["A1-A2 (infeasible)"]
    assert sum(infeasible["failed_steps"].values()) == 2 and sum(infeasible["reasons"].values()) == 2
    draws = report["draws"]["mug"]
    assert draws["infeasible"] == 2 and draws["feasible"] == 2 and draws["draws"] <= draws["max_draws"] == 80
    assert "[mug] draw 0:" in log  # progress goes to stderr


def test_each_step_reports_where_its_time_goes_per_phase_and_the_shares_add_up(small_report):
    report, _ = small_report
    infeasible, feasible = report["mug"]["A1-A2 (infeasible)"], report["mug"]["A1-B4 (feasible)"]
    for cell in (infeasible["phases"], feasible["phases"], feasible["a1_a2_phases"], feasible["b3_b4_phases"]):
        assert cell["n"] == 2
        assert set(cell["median_s"]) == set(cell["share"]) == {"ik", "collision", "rollout", "map", "other"}
        assert sum(cell["share"].values()) == pytest.approx(1.0)
        assert all(value >= 0 for value in cell["median_s"].values())
    # B3-B4 connects roadmap samples: IK and collision queries, no rollout (the refinement stays kinematic).
    b3_b4 = feasible["b3_b4_phases"]
    assert b3_b4["median_s"]["ik"] > 0 and b3_b4["median_s"]["collision"] > 0 and b3_b4["share"]["rollout"] == 0
    # A1-B4's phases are A1-A2's and B3-B4's of the same trials: its IK seconds are at least the larger part's.
    assert feasible["phases"]["median_s"]["ik"] >= b3_b4["median_s"]["ik"] - 1e-12


def test_baseline_ratio_and_agreement_are_reported_per_task(small_report):
    report, log = small_report
    baseline = report["baseline"]
    mug = baseline["per_task"]["mug"]
    assert mug["n"] == 4  # the A1 + A2 chains of the 2 infeasible and 2 feasible trials
    assert mug["ours"]["n"] == mug["drake"]["n"] == 4
    assert mug["ours"]["median_s"] > 0 and mug["drake"]["median_s"] > 0
    assert mug["ratio_median"] > 0 and mug["ratio_of_medians"] > 0 and mug["per_waypoint"]["ratio_median"] > 0
    assert 0.0 <= mug["agreement"] <= 1.0
    assert len(mug["disagreements"]) == round((1.0 - mug["agreement"]) * mug["n"])
    assert baseline["ratio_median"] == pytest.approx(mug["ratio_median"])
    assert "[mug] baseline over 4 chains" in log and "agreement" in log


@pytest.fixture(scope="module")
def connectors(mug_bench):
    """Our connector and the baseline on the mug scenario, with the start configuration and the
    start's EE pose (the scenario's defaults)."""
    connector = mug_bench.planner.connector
    drake = DrakeBaselineConnector(mug_bench.scenario, connector)
    q_full = mug_bench.q_default
    connector.set_configuration(q_full)
    return connector, drake, q_full, connector.end_effector_pose()


def _both(connectors, offset, tolerances):
    """Ours and the baseline from the start along a straight EE path by ``offset`` (m)."""
    connector, drake, q_full, X_start = connectors
    X_goal = RigidTransform(X_start.rotation(), X_start.translation() + np.asarray(offset, dtype=float))
    connector.set_configuration(q_full)
    q = connector.arm()
    connector.set_posture(q)
    ours = connector.connect(X_start, X_goal, q, tolerances=tolerances)
    drake.set_configuration(q_full)
    theirs = drake.connect(X_start, X_goal, q, tolerances=tolerances)
    return ours, theirs, X_goal


def _error(connector, q_arm, X):
    X_reached = connector.end_effector_pose(q_arm)
    return float(np.linalg.norm(X_reached.translation() - X.translation())), rotation_angle(X_reached.rotation(), X.rotation())


def test_baseline_follows_our_waypoints_and_ends_within_the_same_converged_tolerance(connectors):
    connector = connectors[0]
    tolerances = Tolerances()
    ours, theirs, X_goal = _both(connectors, [0.0, 0.0, 0.06], tolerances)
    assert ours.success and theirs.success
    np.testing.assert_array_equal(ours.positions, theirs.positions)
    np.testing.assert_array_equal(ours.rotations, theirs.rotations)
    assert len(ours.q_path) == len(theirs.q_path) == theirs.waypoints == 6
    for q_ours, q_drake, p, R in zip(ours.q_path, theirs.q_path, ours.positions, ours.rotations):
        X = RigidTransform(RotationMatrix(R), p)
        assert tolerances.converged(*_error(connector, q_ours, X))
        assert tolerances.converged(*_error(connector, q_drake, X))
        assert np.abs(q_ours - q_drake).max() < 0.01  # the same IK up to the step rule
    assert tolerances.converged(*_error(connector, theirs.q_end, X_goal))


def test_baseline_iterates_only_until_converged_like_ours(connectors):
    # 1 cm waypoints and a 2.5 cm convergence: neither moves on the first two waypoints.
    tolerances = Tolerances(converged_position_m=0.025, converged_rotation_rad=0.5)
    ours, theirs, _ = _both(connectors, [0.0, 0.0, 0.06], tolerances)
    assert ours.success and theirs.success
    q_start = connectors[2][connectors[0].model.handles.arm_position_indices]
    for path in (ours.q_path, theirs.q_path):
        np.testing.assert_array_equal(path[0], q_start)
        np.testing.assert_array_equal(path[1], q_start)
        assert np.abs(path[2] - q_start).max() > 1e-3


@pytest.mark.parametrize(
    "tolerances, waypoint",
    [
        (Tolerances(transition_position_m=1e-7, transition_rotation_rad=1e-7), 5),  # at_goal fails at the last waypoint
        (Tolerances(path_deviation_m=1e-7, path_deviation_rad=1e-7), 0),  # on_path fails at the first
    ],
)
def test_baseline_fails_where_the_transition_and_path_tolerances_fail_ours(connectors, tolerances, waypoint):
    ours, theirs, _ = _both(connectors, [0.0, 0.0, 0.06], tolerances)
    assert not ours.success and not theirs.success
    assert ours.failed_waypoint == theirs.failed_waypoint == waypoint
    assert ours.reason.kind == theirs.kind == "unreachable"


def test_a_goal_out_of_reach_fails_in_both(connectors):
    ours, theirs, _ = _both(connectors, [0.0, 0.0, 1.5], Tolerances())
    assert not ours.success and not theirs.success
    assert ours.reason.kind == theirs.kind == "unreachable"


def test_one_tolerance_object_and_one_so3_log():
    assert not hasattr(bench, "POSITION_TOLERANCE_M") and not hasattr(bench, "ROTATION_TOLERANCE_RAD")
    assert not hasattr(baseline_module, "_rotation_vector")
    assert bench.summarize is statistics.summarize and bench.DrakeBaselineConnector is DrakeBaselineConnector


def test_draws_are_deterministic_for_a_seed(mug_bench):
    def first(seed, count=4):
        draws = mug_bench.draws(seed)
        return [next(draws) for _ in range(count)]

    a, b = first(7), first(7)
    for x, y in zip(a, b):
        assert x.index == y.index
        np.testing.assert_array_equal(x.b, y.b)
        np.testing.assert_array_equal(x.rpy, y.rpy)
        assert x.pull_back_m == y.pull_back_m
        assert x.X_WE.IsExactlyEqualTo(y.X_WE)
        assert (x.q_arm is None) == (y.q_arm is None)
        if x.q_arm is not None:
            np.testing.assert_allclose(x.q_arm, y.q_arm, rtol=0, atol=1e-12)
    c = first(8)
    assert not np.array_equal(a[0].b, c[0].b)


def test_draws_follow_sec_vi_c(mug_bench):
    rng = mug_bench.rng(0)
    limits = np.array(TASKS["mug"].rpy_range)
    tsr = mug_bench.task.tsr
    for index in range(5):
        draw = mug_bench.draw(rng, index)
        assert tsr.contains(draw.b)
        assert PULL_BACK_M[0] <= draw.pull_back_m <= PULL_BACK_M[1]
        assert np.all(np.abs(draw.rpy) <= limits)
        poses = tsr.poses(draw.b)
        entry = poses[0]
        approach = poses[1].translation() - entry.translation()
        approach /= np.linalg.norm(approach)
        # Pulled back along the approach axis, before the entry.
        offset = entry.translation() - draw.X_WE.translation()
        np.testing.assert_allclose(offset, draw.pull_back_m * approach, atol=1e-12)
        # Orientation: the entry's, perturbed in the EE frame.
        R_relative = entry.rotation().inverse() @ draw.X_WE.rotation()
        np.testing.assert_allclose(R_relative.matrix(), RotationMatrix(RollPitchYaw(draw.rpy)).matrix(), atol=1e-12)
        if draw.q_arm is not None:  # global IK put the EE there
            X = mug_bench.planner.connector.end_effector_pose(draw.q_arm)
            assert np.linalg.norm(X.translation() - draw.X_WE.translation()) < 1e-3


def test_baseline_collision_checker_has_the_planning_models_geometry(mug_bench):
    baseline = DrakeBaselineConnector(mug_bench.scenario, mug_bench.planner.connector)
    model = mug_bench.model
    lower, upper = model.handles.arm_position_limits()
    rng = np.random.default_rng(1)
    verdicts = []
    for _ in range(60):
        q = mug_bench.full_configuration(rng.uniform(lower, upper))
        model.set_positions(q)
        verdicts.append((not model.robot_contacts(), baseline.collision_free(q)))
    assert all(ours == theirs for ours, theirs in verdicts)
    assert any(ours for ours, _ in verdicts) and not all(ours for ours, _ in verdicts)  # both kinds seen
    # The expected contacts of the grasp are switched on and off again.
    allowed = model.handles.expected_contacts("mug")
    pair = sorted(next(iter(allowed)))
    baseline._set_allowed(allowed)
    assert baseline.checker.IsCollisionFilteredBetween(pair[0], pair[1])
    baseline._set_allowed(frozenset())
    assert not baseline.checker.IsCollisionFilteredBetween(pair[0], pair[1])


def test_summarize_cells():
    cell = statistics.summarize([0.3, 0.1, 0.2], target_n=4)
    assert cell["n"] == 3 and cell["short"] and cell["median_s"] == pytest.approx(0.2)
    assert cell["mean_s"] == pytest.approx(0.2) and cell["std_s"] == pytest.approx(0.1)
    empty = statistics.summarize([], target_n=2)
    assert empty["n"] == 0 and empty["median_s"] is None and empty["short"]
    assert statistics.median([3.0, None, float("nan"), 1.0]) == pytest.approx(2.0) and statistics.median([None]) is None
    assert statistics.ratio(1.0, 0.0) is None and statistics.ratio(1.0, 4.0) == pytest.approx(0.25)
    assert statistics.counts(["b", "a", "b"]) == {"a": 1, "b": 2}


def test_cli_knows_the_bench_tasks():
    assert bench_command.BENCH_TASKS == tuple(TASKS)
    assert bench_command.BENCH_DEFAULT_TRIALS == bench.DEFAULT_TRIALS


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["--trials", "0"], "argument --trials: must be >= 1, got 0"),
        (["--trials", "-3"], "argument --trials: must be >= 1, got -3"),
        (["--trials", "many"], "argument --trials: invalid int value: 'many'"),
        (["--tasks", "cup"], "argument --tasks: invalid choice: 'cup'"),
    ],
)
@pytest.mark.slow
def test_bad_input_is_one_line_and_exit_status_2(arguments, message):
    run = subprocess.run([sys.executable, "-m", "sct_drake.cli", "bench", *arguments], capture_output=True, text=True, check=False)
    assert run.returncode == 2
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in run.stderr
    assert run.stdout == ""


@pytest.mark.slow
def test_text_table_of_all_tasks_shows_the_paper_beside_ours(capsys):
    assert cli.main(["bench", "--trials", "2"]) == 0
    text = capsys.readouterr().out
    for label in (
        "Mug",
        "Container",
        "Drawer-H",
        "paper",
        "430 ± 160",
        "2860 ± 1040",
        "80 ± 30",
        "Baseline",
        "ratio",
        "agree",
        "Where the time goes",
        "collision",
        "rollout",
        "of which B3-B4",
    ):
        assert label in text


@pytest.mark.slow
def test_bench_loop_times_the_closed_loop_against_the_same_plant_driven_by_drakes_pid_alone(capsys):
    import json

    from sct_drake.cli import main

    assert main(["bench", "--loop", "drawer_v", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    row = report["loop"]["drawer_v"]
    assert row["completed"] and row["sim_time_s"] > 4.0
    assert row["overhead_ratio"] == pytest.approx(row["cpu_s_per_sim_s"] / row["plant_only_cpu_s_per_sim_s"], rel=0.02)
    assert row["overhead_ratio"] > 1.0  # the Python systems cost above the physics
    # The floor: one no-op Python system at the plant's rate costs something, and less than ours.
    assert row["python_floor_ratio"] == pytest.approx(row["python_floor_cpu_s_per_sim_s"] / row["plant_only_cpu_s_per_sim_s"], rel=0.02)
    assert row["python_floor_ratio"] < row["overhead_ratio"]
    assert main(["bench", "--loop", "no_such_scene"]) == 2
