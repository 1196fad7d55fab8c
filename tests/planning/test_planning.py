"""The planning subsystem end to end: feasibility (A1-A2), refinement (B3-B4), instantiation (B5),
and ``sct-drake check`` (paper sec. V, Fig. 4-5)."""

import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sct_drake.geometry.constraints import GuidanceConstraint, SweptRegionConstraint
from sct_drake.geometry.tsr import pose_distance
from sct_drake.planning import PlanningSubsystem
from sct_drake.planning.refinement import RefinementSettings, evaluate_sample, largest_box_without_infeasible, refine, sampling_steps
from sct_drake.scene.scenario import load_scenario

FEASIBLE = ["container_shelf", "mug_table"]
SCENARIOS = ["container_sideboard", *FEASIBLE]


@pytest.fixture(scope="module")
def planners():
    """One planning subsystem per scenario, built once for this module."""
    return {name: PlanningSubsystem(load_scenario(name)) for name in SCENARIOS}


@pytest.fixture(scope="module")
def plans(planners):
    """``plan_from_start`` of every scenario with the default settings."""
    return {name: planner.plan_from_start() for name, planner in planners.items()}


def _task(planners, plans, name):
    return planners[name].tasks()[plans[name].task_id]


# ------------------------------------------------------------------------------------- A1-A2


def test_container_behind_the_sideboard_is_infeasible_by_collision_with_the_sideboard(plans):
    result = plans["container_sideboard"]  # Fig. 5: the EE is close, the sideboard is in between
    assert not result.feasible
    assert result.feasibility.failed_step in ("A1", "A2")
    assert result.reason.kind == "collision"
    assert "shelf::sideboard" in result.reason.bodies
    # Shared control stays off: no refinement, no SCT.
    assert result.refinement is None and result.sct is None
    assert result.timing_s["refinement"] is None and result.timing_s["instantiation"] is None


@pytest.mark.parametrize("name", FEASIBLE)
def test_reachable_task_is_feasible_and_its_refined_bounds_shrink_inside_the_template(plans, name):
    result = plans[name]
    assert result.feasible and result.reason is None and result.feasibility.failed_step is None
    template, refined = result.bounds, result.refinement.bounds
    assert np.all(refined[:, 0] >= template[:, 0]) and np.all(refined[:, 1] <= template[:, 1])
    assert np.all(refined[:, 0] <= refined[:, 1])
    widths_template = template[:, 1] - template[:, 0]
    widths_refined = refined[:, 1] - refined[:, 0]
    assert np.any(widths_refined < widths_template - 1e-6), (template, refined)


# ---------------------------------------------------------------------------------------- B3-B4


def _share_feasible(planner, task, feasibility, tsr, *, count=100, seed=0):
    rng = np.random.default_rng(seed)
    successes = 0
    for _ in range(count):
        ok, _, _ = evaluate_sample(planner.connector, task, feasibility.b_entry, feasibility.q_entry, tsr.sample(rng))
        successes += ok
    return successes / count


@pytest.mark.slow
@pytest.mark.parametrize("name", FEASIBLE)
def test_samples_of_the_refined_region_connect_far_more_often_than_samples_of_the_template(planners, plans, name):
    planner, result = planners[name], plans[name]
    task = _task(planners, plans, name)
    refined = _share_feasible(planner, task, result.feasibility, result.refinement.refined_tsr)
    template = _share_feasible(planner, task, result.feasibility, task.tsr)
    print(f"{name}: {refined:.0%} of 100 refined samples feasible, {template:.0%} of 100 template samples")
    assert refined >= 0.95, f"{name}: refined {refined:.0%}, template {template:.0%}"
    assert refined > template, f"{name}: refined {refined:.0%}, template {template:.0%}"


@pytest.mark.parametrize("name", FEASIBLE)
def test_refined_box_holds_exactly_for_the_roadmap_samples(plans, name):
    result = plans[name]
    refinement = result.refinement
    refined_tsr, bounds = refinement.refined_tsr, refinement.bounds
    feasible, infeasible = refinement.feasible_samples, refinement.infeasible_samples
    assert len(infeasible) > 0, "the roadmap found no infeasible sample; the check would be empty"
    # No infeasible sample inside B_ref (limits included).
    for b in infeasible:
        assert not refined_tsr.contains(b, tolerance=0.0), b
    # Every limit of a free row is the coordinate of a feasible sample that lies inside B_ref.
    inside = feasible[[refined_tsr.contains(b, tolerance=0.0) for b in feasible]]
    for row in refinement.free_rows:
        for column in (0, 1):
            assert bounds[row, column] in inside[:, row], (row, column)
    # Fixed rows keep the template's values, B_ref lies inside B, and b_entry is in B_ref.
    fixed = [row for row in range(6) if row not in refinement.free_rows]
    np.testing.assert_array_equal(bounds[fixed], result.bounds[fixed])
    assert np.all(bounds[:, 0] >= result.bounds[:, 0]) and np.all(bounds[:, 1] <= result.bounds[:, 1])
    assert refined_tsr.contains(result.feasibility.b_entry, tolerance=0.0)


def test_refinement_is_deterministic_for_a_seed(planners, plans):
    name = "mug_table"
    task, feasibility = _task(planners, plans, name), plans[name].feasibility
    connector = planners[name].connector
    first = refine(connector, task, feasibility, RefinementSettings(seed=5))
    second = refine(connector, task, feasibility, RefinementSettings(seed=5))
    other = refine(connector, task, feasibility, RefinementSettings(seed=6))
    np.testing.assert_array_equal(first.bounds, second.bounds)
    np.testing.assert_array_equal([s.b for s in first.samples], [s.b for s in second.samples])
    assert [s.feasible for s in first.samples] == [s.feasible for s in second.samples]
    # The seed is what picks the samples.
    assert not np.array_equal([s.b for s in first.samples][1:4], [s.b for s in other.samples][1:4])


def test_a_second_plan_from_the_same_configuration_reuses_the_a1_a2_verdict_and_refines_as_the_first(planners, monkeypatch):
    from sct_drake.planning import subsystem

    planner = planners["mug_table"]
    checks = []
    check = subsystem.check_feasibility
    monkeypatch.setattr(subsystem, "check_feasibility", lambda *args, **kwargs: checks.append(1) or check(*args, **kwargs))
    q = planner.model.plant.GetDefaultPositions()
    q[planner.model.handles.arm_position_indices[0]] += 1e-3  # not the configuration of any earlier plan
    first = planner.plan(planner.default_task(), q)
    planner.connector.set_posture(planner.connector.arm() + 0.3)  # as another call (suggest, recheck) may leave it
    again = planner.plan(planner.default_task(), q.copy())
    assert len(checks) == 1 and again.feasibility is first.feasibility
    np.testing.assert_array_equal(again.refinement.bounds, first.refinement.bounds)
    assert [s.feasible for s in again.refinement.samples] == [s.feasible for s in first.refinement.samples]
    q[planner.model.handles.arm_position_indices[0]] += 1e-9  # any change of the configuration checks again
    planner.plan(planner.default_task(), q, refine_region=False)
    assert len(checks) == 2


@pytest.mark.parametrize("max_samples", [0, 3, 8])
def test_max_samples_bounds_the_roadmap(planners, plans, max_samples):
    name = "container_shelf"
    task, feasibility = _task(planners, plans, name), plans[name].feasibility
    result = refine(planners[name].connector, task, feasibility, RefinementSettings(max_samples=max_samples, seed=0))
    assert len(result.samples) == max_samples + 1  # the root b_entry and max_samples new samples
    if max_samples == 0:  # nothing explored: B_ref is the point b_entry
        np.testing.assert_allclose(result.bounds[:, 0], feasibility.b_entry, atol=1e-12)
        np.testing.assert_allclose(result.bounds[:, 1], feasibility.b_entry, atol=1e-12)


# -------------------------------------------------------------------------------------------- B5


@pytest.mark.parametrize("name", FEASIBLE)
def test_sct_is_instantiated_from_the_refined_region(plans, name):
    result = plans[name]
    sct = result.sct
    np.testing.assert_array_equal(sct.tsr.bounds, result.refinement.bounds)
    assert sct.state_names == [state.name for state in sct.task.template.states]
    assert sct.tsr.contains(sct.b_entry)
    np.testing.assert_allclose(sct.b_entry, result.feasibility.b_entry, atol=1e-12)


@pytest.mark.parametrize("name", FEASIBLE)
def test_guidance_runs_from_the_activation_pose_to_the_entry(plans, name):
    sct = plans[name].sct
    guidance = sct.states[0].constraint
    assert isinstance(guidance, GuidanceConstraint)
    entry = sct.tsr.poses(sct.b_entry)[0]
    np.testing.assert_allclose(guidance.pose_at(0.0).GetAsMatrix4(), sct.X_activation.GetAsMatrix4(), atol=1e-12)
    np.testing.assert_allclose(guidance.pose_at(1.0).GetAsMatrix4(), entry.GetAsMatrix4(), atol=1e-12)
    np.testing.assert_allclose(sct.X_activation.GetAsMatrix4(), plans[name].feasibility.X_activation.GetAsMatrix4())
    assert guidance.contains(sct.X_activation) and guidance.contains(entry)


@pytest.mark.slow
@pytest.mark.parametrize("name", FEASIBLE)
def test_every_state_allows_its_own_via_poses_and_projects_every_via_pose_into_itself(plans, name):
    sct = plans[name].sct
    poses = sct.tsr.poses(sct.b_entry)
    for state in sct.states[1:]:
        constraint = state.constraint
        assert isinstance(constraint, SweptRegionConstraint)
        for own in (state.template.from_via, state.template.to_via):
            assert constraint.contains(poses[own]), (state.name, own)
            assert pose_distance(constraint.project(poses[own]), poses[own]) == 0.0
    for state in sct.states:
        for X in [sct.X_activation, *poses]:
            assert state.constraint.contains(state.constraint.project(X)), state.name


@pytest.mark.parametrize("name", FEASIBLE)
def test_region_states_keep_the_ee_out_of_the_refined_away_part_of_the_template(plans, name):
    result = plans[name]
    sct, refined = result.sct, result.refinement.bounds
    state = sct.states[1]  # entry -> pre_grasp
    b_out = sct.b_entry.copy()
    b_out[5] = min(refined[5, 1] + 0.5, result.bounds[5, 1])  # in the template, outside B_ref
    X = _template_tsr(result).poses(b_out)[state.template.from_via]
    projected = state.constraint.project(X)
    assert pose_distance(projected, X) > 0.01
    b = state.constraint.projected_coordinates(X)
    assert sct.tsr.contains(b)
    assert b[5] == pytest.approx(refined[5, 1])


def _template_tsr(result):
    return result.sct.task.tsr


# ---------------------------------------------------------------------------------- the CLI


def _check(*arguments):
    return subprocess.run([sys.executable, "-m", "sct_drake.cli", "check", *arguments], capture_output=True, text=True)


@pytest.mark.slow
def test_check_json_of_a_feasible_task_has_the_design_keys():
    run = _check("mug_table", "--json")
    assert run.returncode == 0, run.stderr
    report = json.loads(run.stdout)
    assert {"feasible", "failed_step", "reason", "bounds", "refined_bounds", "timing_s"} <= set(report)
    assert report["feasible"] is True and report["failed_step"] is None and report["reason"] is None
    assert np.shape(report["bounds"]) == (6, 2) and np.shape(report["refined_bounds"]) == (6, 2)
    assert set(report["timing_s"]) == {"feasibility", "refinement", "instantiation"}
    assert all(isinstance(value, float) and value > 0 for value in report["timing_s"].values())


@pytest.mark.slow
def test_check_json_of_an_infeasible_task_names_step_reason_and_bodies():
    run = _check("container_sideboard", "--json")
    assert run.returncode == 0, run.stderr  # an infeasible task is a completed check
    report = json.loads(run.stdout)
    assert report["feasible"] is False and report["failed_step"] in ("A1", "A2")
    assert set(report["reason"]) == {"kind", "detail", "bodies"}
    assert report["reason"]["kind"] == "collision" and "shelf::sideboard" in report["reason"]["bodies"]
    assert isinstance(report["reason"]["detail"], str) and report["reason"]["detail"]
    assert np.shape(report["bounds"]) == (6, 2) and report["refined_bounds"] is None
    assert report["timing_s"]["feasibility"] > 0
    assert report["timing_s"]["refinement"] is None and report["timing_s"]["instantiation"] is None


def _malformed(tmp_path):
    bad = tmp_path / "broken.yaml"
    bad.write_text("robot: [1, 2\n")
    return str(bad)


@pytest.mark.parametrize(
    "arguments, message",
    [
        (lambda tmp: ["kitchen"], "unknown scenario 'kitchen'"),
        (lambda tmp: ["mug_table", "--task", "teapot"], "unknown task 'teapot'"),
        (lambda tmp: [_malformed(tmp)], "broken.yaml"),
    ],
    ids=["unknown-scenario", "unknown-task", "malformed-file"],
)
@pytest.mark.slow
def test_check_bad_input_is_one_line_on_stderr_and_exit_status_2(tmp_path, arguments, message):
    run = _check(*arguments(tmp_path), "--json")
    assert run.returncode == 2
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, run.stderr
    assert message in lines[0] and "Traceback" not in run.stderr
    assert run.stdout == ""


# --------------------------------------------------------- properties of B4 on random point sets

GRID = 0.05  # coordinates on a grid, so that no two differ by less than the B4 tolerance


@st.composite
def point_sets(draw):
    """(b_entry, feasible, infeasible, free, scale): the entry is feasible; no infeasible point is the entry."""
    free = np.array(sorted(draw(st.sets(st.integers(0, 5), min_size=1, max_size=3))))
    coordinate = st.integers(-10, 10).map(lambda k: k * GRID)
    point = st.lists(coordinate, min_size=6, max_size=6).map(np.array)
    entry = draw(point)
    others = draw(st.lists(point, min_size=0, max_size=15))
    bad = draw(st.lists(point.filter(lambda p: not np.array_equal(p[free], entry[free])), min_size=0, max_size=15))
    feasible = np.array([entry, *others])
    infeasible = np.array(bad).reshape(-1, 6)
    scale = np.array(draw(st.lists(st.sampled_from([0.03, 0.35, 1.0]), min_size=free.size, max_size=free.size)))
    return entry, feasible, infeasible, free, scale


B4_SETTINGS = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@B4_SETTINGS
@given(point_sets())
def test_largest_box_contains_the_entry(case):
    entry, feasible, infeasible, free, scale = case
    lo, hi = largest_box_without_infeasible(entry, feasible, infeasible, free, scale)
    assert np.all(lo <= entry[free]) and np.all(entry[free] <= hi)


@B4_SETTINGS
@given(point_sets())
def test_largest_box_contains_no_infeasible_point(case):
    entry, feasible, infeasible, free, scale = case
    lo, hi = largest_box_without_infeasible(entry, feasible, infeasible, free, scale)
    for p in infeasible[:, free]:
        assert not np.all((p >= lo) & (p <= hi)), (p, lo, hi)


@B4_SETTINGS
@given(point_sets())
def test_largest_box_limits_are_coordinates_of_feasible_points_inside_it(case):
    entry, feasible, infeasible, free, scale = case
    lo, hi = largest_box_without_infeasible(entry, feasible, infeasible, free, scale)
    points = feasible[:, free]
    inside = points[np.all((points >= lo) & (points <= hi), axis=1)]
    for d in range(free.size):
        assert lo[d] in inside[:, d] and hi[d] in inside[:, d], (d, lo, hi)


def test_largest_box_cuts_just_inside_the_infeasible_point_on_a_hand_worked_example():
    # One free row (z): feasible at -2 .. 2, infeasible at 1.5: B_ref = [-2, 1].
    free = np.array([2])
    entry = np.zeros(6)
    feasible = np.zeros((5, 6))
    feasible[:, 2] = [-2, -1, 0, 1, 2]
    infeasible = np.zeros((1, 6))
    infeasible[0, 2] = 1.5
    lo, hi = largest_box_without_infeasible(
        entry, feasible, infeasible, free, sampling_steps(np.array([[0, 0]] * 2 + [[-2, 2]] + [[0, 0]] * 3))[free]
    )
    np.testing.assert_array_equal(lo, [-2.0])
    np.testing.assert_array_equal(hi, [1.0])


def test_largest_box_cuts_the_row_that_keeps_the_larger_box():
    # Two free rows; the infeasible point (0.1, 2) sits at the top edge: cutting y keeps the wide x range.
    free = np.array([0, 1])
    entry = np.zeros(6)
    feasible = np.zeros((5, 6))
    feasible[:, :2] = [[0, 0], [-2, 0], [2, 0], [0, 1], [0, 2]]
    infeasible = np.zeros((1, 6))
    infeasible[0, :2] = [0.1, 2]
    lo, hi = largest_box_without_infeasible(entry, feasible, infeasible, free, np.array([1.0, 1.0]))
    np.testing.assert_array_equal(lo, [-2.0, 0.0])
    np.testing.assert_array_equal(hi, [2.0, 1.0])
