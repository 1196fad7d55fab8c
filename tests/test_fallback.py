"""The fallback search on refusal (issue 16, paper sec. VI-D future work): suggestions are feasible
by construction, lie within the radius, are deterministic for a seed; ``check --suggest``."""

import json
import re

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from cli_helpers import run_cli
from sct_drake.experiments.bench import TASKS, TaskBench
from sct_drake.experiments.suggest import infeasible_starts, simulate_from
from sct_drake.planning.fallback import Suggestion, suggest_activation_pose, suggestion_in_words
from sct_drake.planning.feasibility import check_feasibility
from sct_drake.scenario import scenario_path
from sct_drake.tsr import pose_distance


@pytest.fixture(scope="module")
def mug_bench():
    return TaskBench(TASKS["mug"])


#: A time budget that never binds here (the machine may be loaded): the deterministic caps decide.
BUDGET_S = 30.0


@pytest.fixture(scope="module")
def mug_refusals(mug_bench):
    """Three of the bench's first four infeasible Mug starts: a refusal on the controller's path
    and two starts with the hand in the table (the second, draw 9, has no suggestion)."""
    starts = infeasible_starts(mug_bench, 4, 0)
    return [starts[0], starts[2], starts[3]]


@pytest.fixture(scope="module")
def mug_suggestions(mug_bench, mug_refusals):
    return [suggest_activation_pose(mug_bench.planner.connector, mug_bench.task, q_full, seed=0, budget_s=BUDGET_S)
            for _, q_full, _ in mug_refusals]


def _with_arm(bench, q_full, q_arm):
    q = np.array(q_full, dtype=float)
    q[bench.arm_indices] = q_arm
    return q


def _ee_pose(bench, q_full) -> RigidTransform:
    connector = bench.planner.connector
    connector.set_configuration(q_full)
    return connector.end_effector_pose()


def test_a_suggestion_rechecked_by_a1_a2_from_its_configuration_is_feasible(mug_bench, mug_refusals, mug_suggestions):
    assert all(result.suggestion is not None for result in mug_suggestions), [r.reason for r in mug_suggestions]
    for (_, q_full, refused), result in zip(mug_refusals, mug_suggestions):
        assert not refused.feasible
        again = check_feasibility(mug_bench.planner.connector, mug_bench.task, _with_arm(mug_bench, q_full, result.suggestion.q))
        assert again.feasible, again.reason


def test_a_suggestion_is_the_ee_pose_of_its_configuration_within_the_radius(mug_bench, mug_refusals, mug_suggestions):
    for (_, q_full, _), result in zip(mug_refusals, mug_suggestions):
        s = result.suggestion
        X_there = _ee_pose(mug_bench, _with_arm(mug_bench, q_full, s.q))
        assert np.allclose(X_there.translation(), s.xyz, atol=1e-9)
        assert np.allclose(RollPitchYaw(X_there.rotation()).vector(), s.rpy, atol=1e-9)
        X_cur = _ee_pose(mug_bench, q_full)
        assert s.displacement_m == pytest.approx(np.linalg.norm(X_there.translation() - X_cur.translation()))
        assert pose_distance(X_cur, X_there) == pytest.approx(s.distance_m)
        assert s.distance_m <= 0.3
        assert 0 < s.time_s <= BUDGET_S


def test_a_small_radius_is_respected(mug_bench, mug_refusals):
    _, q_full, _ = mug_refusals[0]
    result = suggest_activation_pose(mug_bench.planner.connector, mug_bench.task, q_full, radius_m=0.05, seed=0)
    if result.suggestion is not None:
        assert pose_distance(_ee_pose(mug_bench, q_full), result.suggestion.pose) <= 0.05 + 1e-9
    else:
        assert "0.05 m" in result.reason


def test_nothing_within_a_tiny_radius_gives_none_and_a_reason(mug_bench, mug_refusals):
    _, q_full, _ = mug_refusals[0]
    result = suggest_activation_pose(mug_bench.planner.connector, mug_bench.task, q_full, radius_m=0.001, seed=0)
    assert result.suggestion is None
    assert "within 0.001 m" in result.reason


def test_the_search_is_deterministic_for_a_seed(mug_bench, mug_refusals, mug_suggestions):
    _, q_full, _ = mug_refusals[1]
    again = suggest_activation_pose(mug_bench.planner.connector, mug_bench.task, q_full, seed=0, budget_s=BUDGET_S)
    first = mug_suggestions[1].suggestion
    assert again.suggestion.q == first.q and again.suggestion.xyz == first.xyz and again.suggestion.source == first.source


def test_bad_search_arguments_are_refused(mug_bench, mug_refusals):
    _, q_full, _ = mug_refusals[0]
    for kwargs in ({"radius_m": 0.0}, {"radius_m": float("nan")}, {"budget_s": -1.0}):
        with pytest.raises(ValueError):
            suggest_activation_pose(mug_bench.planner.connector, mug_bench.task, q_full, **kwargs)


def test_the_words_name_the_directions_in_the_wheelchair_frame():
    s = Suggestion(xyz=(0, 0, 0), rpy=(0, 0, 0), q=(), displacement_m=0.13, rotation_rad=0.35, time_s=0.1,
                   offset_xyz=(0.004, 0.12, -0.05))
    assert suggestion_in_words(s) == "12 cm to the left, 5 cm lower and the hand turned 20°"
    assert suggestion_in_words(Suggestion((0, 0, 0), (0, 0, 0), (), 0.0, 0.0, 0.1)) == "where the hand is now (within 1 cm)"


def _refused_mug_scenario(tmp_path, q_arm):
    text = scenario_path("mug_table").read_text()
    start = "start_configuration: [" + ", ".join(f"{v:.6f}" for v in q_arm) + "]"
    path = tmp_path / "mug_refused.yaml"
    path.write_text(re.sub(r"start_configuration: \[[^\]]*\]", start, text))
    return path


def test_check_suggest_json_has_the_suggestion_fields(tmp_path, mug_bench, mug_refusals):
    connector = mug_bench.planner.connector
    connector.set_configuration(mug_bench.q_default)
    draw = next(d for d, _, _ in mug_refusals if connector.check_configuration(d.q_arm) is None)  # a scenario may not start in collision
    status, out, err = run_cli(["check", str(_refused_mug_scenario(tmp_path, draw.q_arm)), "--suggest", "--json"])
    assert status == 0, err
    report = json.loads(out)
    assert report["feasible"] is False
    s = report["suggestion"]
    assert set(s) >= {"xyz", "rpy", "q", "displacement_m", "rotation_rad", "time_s"}
    assert len(s["xyz"]) == 3 and len(s["rpy"]) == 3 and len(s["q"]) == 8
    assert report["suggestion_reason"] is None
    status, out, _ = run_cli(["check", str(_refused_mug_scenario(tmp_path, draw.q_arm)), "--suggest"])
    assert status == 0 and "suggestion: feasible from " in out


def test_check_suggest_on_a_feasible_task_has_a_null_suggestion():
    status, out, _ = run_cli(["check", "mug_table", "--suggest", "--json"])
    report = json.loads(out)
    assert status == 0 and report["feasible"] and report["suggestion"] is None and "feasible" in report["suggestion_reason"]


def test_container_sideboard_has_no_suggestion_and_says_why():
    """The bottle behind the sideboard (Fig. 5) cannot be grasped from anywhere near: the entries
    from the shelf's open side are beyond the arm's dexterous reach, the others meet the sideboard."""
    status, out, _ = run_cli(["check", "container_sideboard", "--suggest", "--json"])
    report = json.loads(out)
    assert status == 0 and not report["feasible"]
    assert report["suggestion"] is None
    assert "passed A2" in report["suggestion_reason"]


@pytest.mark.parametrize("radius", ["0", "-0.1", "nan", "3", "abc"])
def test_a_bad_radius_is_one_line_and_status_2(radius):
    status, out, err = run_cli(["check", "mug_table", "--suggest", "--radius", radius])
    assert status == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "--radius" in err


def test_a_simulation_from_a_suggestion_completes_the_task(tmp_path, mug_bench, mug_refusals, mug_suggestions):
    """The scenario whose start is the suggestion's configuration, written to a file: the task is
    checked, activated there and completed (the closed loop with contact)."""
    path = _refused_mug_scenario(tmp_path, mug_suggestions[0].suggestion.q)
    status, out, err = run_cli(["simulate", str(path), "--json"])
    assert status == 0, err
    report = json.loads(out)
    assert report["activated"] and report["success"], report["states"]
    in_memory = simulate_from(mug_bench, np.array(mug_suggestions[1].suggestion.q))  # a start in the table, moved out
    assert in_memory.activated and in_memory.success, in_memory.states


def test_draw_suggestion_puts_a_ghost_hand_and_an_arrow_in_meshcat(mug_bench, mug_refusals, mug_suggestions):
    from pydrake.geometry import Meshcat, MeshcatParams

    from sct_drake import visualization

    meshcat = Meshcat(MeshcatParams(port=0))
    (_, q_full, _), result = mug_refusals[0], mug_suggestions[0]
    visualization.draw_suggestion(meshcat, mug_bench.model, q_full, result.suggestion.q)
    assert meshcat.HasPath("/drake/explanation/suggestion/ghost")
    assert meshcat.HasPath("/drake/explanation/suggestion/arrow/head") == (result.suggestion.displacement_m > 0.01)
