"""The reachability map (``sct_drake.planning.reachability_map``): the shell never refuses
what the arm reaches (a property over random configurations), it does refuse what lies beyond, the
planner refuses with it exactly what the map-free planner refuses; the sampled map's queries round
trip; the cache; ``sct-drake reachability``."""

import contextlib
import io
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.math import RigidTransform, RotationMatrix

from sct_drake import cli
from sct_drake.experiments.table2.bench import TASKS, TaskBench
from sct_drake.planning import PlanningSubsystem
from sct_drake.planning.arm_reach import SHOULDER_GRID, ShoulderReach, joint_box
from sct_drake.planning.connect import Connector
from sct_drake.planning.feasibility import check_feasibility
from sct_drake.planning.model import PlanningModel
from sct_drake.planning.reachability_map import (
    ReachabilityMap,
    ReachabilitySettings,
    ReachShell,
    cache_path,
    load_or_build,
    map_key,
    planner_map,
    shell_only,
)
from sct_drake.planning.refinement import evaluate_sample
from sct_drake.scene.scenario import load_scenario

SCENARIOS = ("drawer_h_side", "mug_table_jaco2")  # the EDAN-like arm (a mount lever before the shoulder) and the JACO2


@pytest.fixture(scope="module", params=SCENARIOS)
def robot(request):
    model = PlanningModel(load_scenario(request.param))
    return model, shell_only(model.handles)


def _tcp_position(model, fractions) -> np.ndarray:
    """The TCP (world) of the arm at ``fractions`` of each joint's range (0: lower limit, 1: upper)."""
    handles = model.handles
    lower, upper = handles.arm_position_limits()
    lower, upper = np.where(np.isfinite(lower), lower, -np.pi), np.where(np.isfinite(upper), upper, np.pi)
    context = model.plant.CreateDefaultContext()
    q = model.plant.GetDefaultPositions()
    q[handles.arm_position_indices] = lower + np.asarray(fractions) * (upper - lower)
    model.plant.SetPositions(context, q)
    return handles.end_effector_frame.CalcPoseInWorld(context).translation()


fractions = st.lists(st.floats(0.0, 1.0), min_size=8, max_size=8)  # the first n of them for an n-joint arm
unit_vectors = st.tuples(*[st.floats(-1.0, 1.0)] * 3).filter(lambda v: np.linalg.norm(v) > 1e-3).map(lambda v: np.asarray(v) / np.linalg.norm(v))


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(fraction=fractions, direction=unit_vectors, along=st.floats(0.0, 1.0), tolerance=st.sampled_from([0.0, 0.005, 0.02]))
def test_the_shell_never_refuses_a_position_within_the_tolerance_of_a_reached_tcp(robot, fraction, direction, along, tolerance):
    model, reach_map = robot
    p = _tcp_position(model, fraction[: len(model.handles.arm_joints)])
    assert reach_map.beyond_reach(p + along * tolerance * direction, tolerance) is None


@settings(max_examples=300, deadline=None)
@given(before=st.lists(st.floats(0.0, 1.0), min_size=3, max_size=3), tolerance=st.sampled_from([0.0, 0.02]))
def test_the_stretched_arm_pushed_out_by_the_tolerance_is_never_refused(before, tolerance):
    """The EDAN-like arm stretched straight from the shoulder (the joints after it at zero: the TCP
    exactly ``reach`` from the shoulder) at any place of the shoulder: the shell's tightest case."""
    model, reach_map = _stretched()
    handles = model.handles
    shoulder = handles.arm_joints.index(handles.shoulder_joint)
    lower, upper = handles.arm_position_limits()
    context = model.plant.CreateDefaultContext()
    q = model.plant.GetDefaultPositions()
    arm = handles.arm_position_indices
    q[arm] = 0.0
    q[arm[: shoulder + 1]] = lower[: shoulder + 1] + np.asarray(before[: shoulder + 1]) * (upper - lower)[: shoulder + 1]
    model.plant.SetPositions(context, q)
    S = handles.shoulder_joint.frame_on_child().CalcPoseInWorld(context).translation()
    tcp = handles.end_effector_frame.CalcPoseInWorld(context).translation()
    assert np.linalg.norm(tcp - S) == pytest.approx(reach_map.shell.reach, abs=1e-9)
    out = tcp + tolerance * (tcp - S) / np.linalg.norm(tcp - S)
    assert reach_map.beyond_reach(out, tolerance) is None


_STRETCHED = {}


def _stretched():
    if not _STRETCHED:
        model = PlanningModel(load_scenario("mug_table"))
        _STRETCHED["robot"] = (model, shell_only(model.handles))
    return _STRETCHED["robot"]


@settings(max_examples=200, deadline=None)
@given(fraction=fractions)
def test_every_place_of_the_shoulder_lies_within_the_slack_of_a_grid_point(robot, fraction):
    model, reach_map = robot
    handles = model.handles
    lower, upper = handles.arm_position_limits()
    context = model.plant.CreateDefaultContext()
    q = model.plant.GetDefaultPositions()
    n = len(handles.arm_joints)
    q[handles.arm_position_indices] = np.where(np.isfinite(lower), lower, -np.pi) + np.asarray(fraction[:n]) * (
        np.where(np.isfinite(upper), upper, np.pi) - np.where(np.isfinite(lower), lower, -np.pi)
    )
    model.plant.SetPositions(context, q)
    shoulder = reach_map.to_base(handles.shoulder_joint.frame_on_child().CalcPoseInWorld(context).translation())
    shell = reach_map.shell
    assert np.linalg.norm(shell.centres - shoulder, axis=1).min() <= shell.slack + 1e-12


@settings(max_examples=50, deadline=None)
@given(i=st.integers(0, SHOULDER_GRID - 1), j=st.integers(0, SHOULDER_GRID - 1))
def test_the_shoulder_grid_holds_the_shoulder_placed_at_its_pair_of_mount_joint_values(robot, i, j):
    model, _ = robot
    handles = model.handles
    reach = ShoulderReach(handles)
    before = handles.arm_joints.index(handles.shoulder_joint)
    lower, upper = joint_box(handles)
    grids = [np.linspace(lower[k], upper[k], SHOULDER_GRID) for k in range(before)]
    q = model.plant.GetDefaultPositions()
    q[handles.arm_position_indices[:before]] = [grids[0][j], grids[1][i]] if before == 2 else [grids[0][j]]  # meshgrid's order: the first fastest
    context = model.plant.CreateDefaultContext()
    model.plant.SetPositions(context, q)
    index = i * SHOULDER_GRID + j if before == 2 else j
    assert len(reach.positions) == SHOULDER_GRID**before
    np.testing.assert_allclose(reach.positions[index], handles.shoulder_joint.frame_on_child().CalcPoseInWorld(context).translation(), atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(direction=unit_vectors, beyond=st.floats(1e-3, 1.0))
def test_the_shell_refuses_what_lies_beyond_the_stretched_arm_from_every_shoulder_place(robot, direction, beyond):
    model, reach_map = robot
    shell = reach_map.shell
    tolerance = 0.02
    # Beyond the shell from its farthest place in that direction: beyond from all of them.
    p_B = shell.middle + direction * (shell.spread + shell.reach + shell.slack + tolerance + beyond)
    X_WB = RigidTransform(RotationMatrix(reach_map.R_BW), reach_map.p_BW).inverse()
    found = reach_map.beyond_reach(X_WB @ p_B, tolerance)
    assert found is not None and found > tolerance
    assert found == pytest.approx(np.linalg.norm(shell.centres - p_B, axis=1).min() - shell.reach - shell.slack, abs=shell._coarse_slack + 1e-9)


def test_a_shell_of_an_arm_with_a_joint_that_is_not_revolute_refuses_nothing():
    shell = ReachShell(np.zeros((1, 3)), 0.0, 1.0, enabled=False)
    assert shell.beyond(np.array([100.0, 0.0, 0.0]), 0.0) is None


def test_a_goal_the_shell_refuses_fails_the_map_free_connect_too():
    model = PlanningModel(load_scenario("drawer_h_side"))
    connector = Connector(model)
    reach_map = shell_only(model.handles)
    shoulder = model.handles.shoulder_joint.frame_on_child().CalcPoseInWorld(model.plant.CreateDefaultContext()).translation()
    rng = np.random.default_rng(7)
    refused = 0
    for _ in range(30):
        direction = rng.normal(size=3)
        for distance in (0.95, 1.04, 1.1):
            connector.set_configuration(model.plant.GetDefaultPositions())
            X = connector.end_effector_pose()
            goal = RigidTransform(X.rotation(), shoulder + distance * direction / np.linalg.norm(direction))
            if reach_map.beyond_reach(goal.translation(), connector.tolerances.transition_position_m) is not None:
                refused += 1
                assert not connector.connect(X, goal, connector.arm()).success
    assert 0 < refused < 90  # some refused, not all (0.95 m lies within reach)


@pytest.fixture(scope="module")
def drawer_bench():
    return TaskBench(TASKS["drawer_h"])


@pytest.mark.slow
def test_the_planner_refuses_with_the_map_what_it_refuses_without_at_the_same_step(drawer_bench):
    planner = drawer_bench.planner
    assert planner.connector.reachability is not None
    without = PlanningSubsystem(drawer_bench.scenario, reachability=False)
    refused_by_map = 0
    for draw in drawer_bench.draws(0):
        if draw.index >= 30:
            break
        if draw.q_arm is None:
            continue
        q_full = drawer_bench.full_configuration(draw.q_arm)
        ours = check_feasibility(planner.connector, drawer_bench.task, q_full)
        theirs = check_feasibility(without.connector, drawer_bench.task, q_full)
        assert (ours.feasible, ours.failed_step) == (theirs.feasible, theirs.failed_step), draw.index
        if ours.reason is not None and "reachability map" in ours.reason.detail:
            refused_by_map += 1
            assert ours.reason.kind == theirs.reason.kind == "unreachable" and ours.phases_s["map"] > 0
    assert refused_by_map > 0  # the bench's Drawer-H has grasps beyond the reach of any shoulder place


def test_a_roadmap_sample_beyond_the_shell_is_infeasible_before_any_connect(drawer_bench):
    connector, task = drawer_bench.planner.connector, drawer_bench.task
    connector.set_configuration(drawer_bench.q_default)
    X = connector.end_effector_pose()
    b_near = task.tsr.closest(X)
    b_far = b_near.copy()
    b_far[:3] += [0.0, 0.0, 5.0]  # five metres up the TSR's frame (its bounds do not matter to evaluate_sample)
    before = connector.times.snapshot()
    ok, reason, q = evaluate_sample(connector, task, b_near, connector.arm(), b_far)
    spent = connector.times.since(before, total_s=0.0)
    assert not ok and q is None and reason.kind == "unreachable" and "reachability map" in reason.detail
    assert spent["ik"] == 0.0 and spent["collision"] == 0.0 and spent["map"] > 0.0  # refused before any connect


@pytest.fixture(scope="module")
def small_map(tmp_path_factory):
    model = PlanningModel(load_scenario("mug_table"))
    settings = ReachabilitySettings(samples=3000, voxel_m=0.1, direction_bins=16, seed=3)
    reach_map = ReachabilityMap.build(model.handles, settings)
    path = tmp_path_factory.mktemp("maps") / "map.npz"
    size = reach_map.save(path)
    return model, settings, reach_map, path, size


def test_the_pose_of_a_stored_seed_is_reached_and_seeds_its_own_bin(small_map):
    model, settings, reach_map, _, _ = small_map
    context = model.plant.CreateDefaultContext()
    q = model.plant.GetDefaultPositions()
    rng = np.random.default_rng(0)
    for index in rng.choice(len(reach_map.seed_keys), 50, replace=False):
        q[model.handles.arm_position_indices] = reach_map.seed_configurations[index]
        model.plant.SetPositions(context, q)
        X = model.handles.end_effector_frame.CalcPoseInWorld(context)
        assert reach_map.reached(X) and reach_map.reachability(X.translation()) > 0
        seed = reach_map.seed(X)
        np.testing.assert_allclose(seed, reach_map.seed_configurations[index])  # the first sample of the bin is the seed


def test_nothing_is_reached_far_outside_the_arm(small_map):
    model, _, reach_map, _, _ = small_map
    far = RigidTransform([10.0, 10.0, 10.0])
    assert not reach_map.reached(far) and reach_map.seed(far) is None and reach_map.reachability(far.translation()) == 0.0


def test_a_saved_map_loads_back_with_the_same_answers(small_map):
    model, _, reach_map, path, size = small_map
    loaded = ReachabilityMap.load(path).place(model.handles)
    assert size == path.stat().st_size > 0
    for name in ("counts", "masks", "seed_keys", "seed_configurations", "directions", "origin"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(reach_map, name))
    np.testing.assert_array_equal(loaded.shell.centres, reach_map.shell.centres)
    rng = np.random.default_rng(1)
    for _ in range(50):
        X = RigidTransform(rng.uniform(-1, 1, 3) * 0.3 + [0.6, -0.4, 0.9])
        assert loaded.reached(X) == reach_map.reached(X)
        assert loaded.beyond_reach(X.translation() * 2.0, 0.02) == reach_map.beyond_reach(X.translation() * 2.0, 0.02)


def test_the_cache_key_follows_the_settings_and_the_kinematics_and_a_second_call_loads(tmp_path, monkeypatch):
    monkeypatch.setenv("SCT_DRAKE_CACHE", str(tmp_path))
    models = [PlanningModel(load_scenario(name)) for name in ("mug_table", "mug_table_jaco2", "container_shelf")]  # (kept alive: they own the plants)
    edan, jaco, edan_again = (model.handles for model in models)
    settings = ReachabilitySettings(samples=500)
    assert map_key(edan, settings) != map_key(edan, ReachabilitySettings(samples=501)) != map_key(jaco, settings)
    assert map_key(edan, settings) == map_key(edan_again, settings)  # the same robot in another scenario
    first = load_or_build(edan, settings)
    second = load_or_build(edan, settings)
    assert first[1] == second[1] == cache_path(edan, settings) and str(first[1]).startswith(str(tmp_path))
    assert (first[2], second[2]) == (False, True)
    np.testing.assert_array_equal(first[0].masks, second[0].masks)
    assert planner_map(edan).meta.get("shell_only")  # the planner takes the shell alone, never the file
    np.testing.assert_array_equal(planner_map(edan).shell.centres, first[0].shell.centres)  # the file's shell, computed


def test_the_command_builds_reports_and_then_loads_from_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SCT_DRAKE_CACHE", str(tmp_path))

    def run():
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = cli.main(["reachability", "mug_table", "--samples", "2000", "--voxel", "0.1", "--json"])
        assert status == 0
        return json.loads(out.getvalue()), err.getvalue()

    built, log = run()
    assert not built["cached"] and built["size_bytes"] > 0 and built["build_time_s"] > 0 and "100%" in log
    assert built["reached_voxels"] > 0 and built["shell"]["enabled"] and built["shell"]["slack_m"] <= 5e-4
    assert set(built["query_us"]) == {"beyond_reach", "reached", "seed"}
    loaded, _ = run()
    assert loaded["cached"] and loaded["file"] == built["file"] and loaded["size_bytes"] == built["size_bytes"]


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["reachability", "kitchen"], "unknown scenario 'kitchen'"),
        (["reachability", "mug_table", "--voxel", "0"], "--voxel"),
        (["reachability", "mug_table", "--directions", "65"], "at most 64"),
    ],
)
def test_bad_input_is_one_line_and_exit_status_2(arguments, message, capsys):
    try:
        status = cli.main(arguments)
    except SystemExit as stop:  # argparse's own usage errors
        status = stop.code
    assert status == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_a_start_pose_no_restart_solves_is_solved_from_the_map_s_seed(small_map, monkeypatch):
    import dataclasses

    from sct_drake.planning import ik
    from sct_drake.scene.scenario import Pose, replace

    model, _, reach_map, _, _ = small_map
    handles = model.handles
    # A pose a stored seed reached, clear of the scene (a start must not collide).
    context = model.plant.CreateDefaultContext()
    q = model.plant.GetDefaultPositions()
    connector = Connector(model)
    for seed in reach_map.seed_configurations:
        q[handles.arm_position_indices] = seed
        connector.set_configuration(q)
        if connector.check_configuration(seed.astype(float)) is None:
            break
    model.plant.SetPositions(context, q)
    X = handles.end_effector_frame.CalcPoseInWorld(context)
    from pydrake.math import RollPitchYaw

    pose = Pose(list(X.translation()), list(np.degrees(RollPitchYaw(X.rotation()).vector())))
    scenario = replace(handles.scenario, robot=dataclasses.replace(handles.scenario.robot, start_configuration=[], start_pose=pose))
    map_seed = reach_map.seed(X)
    solve = ik.solve_ik
    calls = []

    def only_from_the_map(model, X_WE, q_seed, **kwargs):  # the restarts all fail; the map's seed (and what it reaches) solves
        calls.append(np.asarray(q_seed, dtype=float))
        started_at_map = any(np.allclose(c, map_seed) for c in calls)
        return solve(model, X_WE, q_seed, **kwargs) if started_at_map else None

    monkeypatch.setattr(ik, "solve_ik", only_from_the_map)
    monkeypatch.setattr(ik, "cached_map", lambda handles: reach_map)
    resolved = ik.resolve_start_pose(scenario)
    assert len(calls) == 2 * (ik.START_POSE_RESTARTS + 1) + 2  # every restart twice (pose, then collision-free), then the map's
    np.testing.assert_allclose(calls[-2], map_seed)
    q_resolved = np.array(resolved.robot.start_configuration)
    q[handles.arm_position_indices] = q_resolved
    model.plant.SetPositions(context, q)
    assert np.linalg.norm(handles.end_effector_frame.CalcPoseInWorld(context).translation() - X.translation()) < 1e-3


def test_the_command_has_help_and_runs_as_a_module_too():
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-m", "sct_drake.apps.reachability_command", "--help"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 and "--samples" in run.stdout and "--rebuild" in run.stdout and "reachability map" in run.stdout
    help_text = io.StringIO()
    with contextlib.redirect_stdout(help_text), pytest.raises(SystemExit) as stop:
        cli.main(["reachability", "--help"])
    assert stop.value.code == 0 and "--directions" in help_text.getvalue()
