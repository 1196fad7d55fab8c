"""The fallback search on refusal (paper sec. VI-D future work): suggestions are feasible
by construction, lie within the radius, are deterministic for a seed; ``check --suggest``; the
bottle behind the sideboard (Fig. 5) has a suggestion, from which the task is completed."""

import json
import re

import numpy as np
import pytest
from cli_helpers import run_cli
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from sct_drake.experiments.beyond.suggest import infeasible_starts, simulate_at, simulate_from
from sct_drake.experiments.table2.bench import TASKS, TaskBench
from sct_drake.geometry.tsr import TaskSpaceRegion, pose_distance
from sct_drake.planning import PlanningSubsystem
from sct_drake.planning.fallback import Suggestion, stratified_samples, suggest_activation_pose, suggestion_in_words, user_side_rotations
from sct_drake.planning.feasibility import check_feasibility
from sct_drake.scene.scenario import load_scenario, scenario_path


@pytest.fixture(scope="module")
def mug_bench():
    return TaskBench(TASKS["mug"])


#: A time budget that never binds here (the machine may be loaded): the deterministic caps decide.
BUDGET_S = 30.0


@pytest.fixture(scope="module")
def mug_refusals(mug_bench):
    """Three of the bench's first four infeasible Mug starts (draws 0, 19 and 23): a refusal on the
    controller's path and two starts with the hand in the table (draw 9, left out, is refused for
    the arm in the virtual walls)."""
    starts = infeasible_starts(mug_bench, 4, 0)
    return [starts[0], starts[2], starts[3]]


@pytest.fixture(scope="module")
def mug_suggestions(mug_bench, mug_refusals):
    return [suggest_activation_pose(mug_bench.planner.connector, mug_bench.task, q_full, seed=0, budget_s=BUDGET_S) for _, q_full, _ in mug_refusals]


def _with_arm(bench, q_full, q_arm):
    q = np.array(q_full, dtype=float)
    q[bench.arm_indices] = q_arm
    return q


def _ee_pose(bench, q_full) -> RigidTransform:
    connector = bench.planner.connector
    connector.set_configuration(q_full)
    return connector.end_effector_pose()


@pytest.mark.slow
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
    s = Suggestion(xyz=(0, 0, 0), rpy=(0, 0, 0), q=(), displacement_m=0.13, rotation_rad=0.35, time_s=0.1, offset_xyz=(0.004, 0.12, -0.05))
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
    # A budget no load reaches: the test is of the fields, not of the machine's speed.
    status, out, err = run_cli(["check", str(_refused_mug_scenario(tmp_path, draw.q_arm)), "--suggest", "--budget", "120", "--json"])
    assert status == 0, err
    report = json.loads(out)
    assert report["feasible"] is False
    s = report["suggestion"]
    assert set(s) >= {"xyz", "rpy", "q", "displacement_m", "rotation_rad", "time_s"}
    assert len(s["xyz"]) == 3 and len(s["rpy"]) == 3 and len(s["q"]) == 8
    assert report["suggestion_reason"] is None
    status, out, _ = run_cli(["check", str(_refused_mug_scenario(tmp_path, draw.q_arm)), "--suggest", "--budget", "120"])
    assert status == 0 and "suggestion: feasible from " in out


@pytest.mark.parametrize("budget", ["0", "-1", "nan", "soon"])
def test_check_suggest_refuses_a_budget_that_is_not_a_positive_number_of_seconds(budget):
    status, _, err = run_cli(["check", "mug_table", "--suggest", "--budget", budget])
    assert status == 2 and "--budget" in err and len(err.strip().splitlines()) == 1


def test_check_suggest_on_a_feasible_task_has_a_null_suggestion():
    status, out, _ = run_cli(["check", "mug_table", "--suggest", "--json"])
    report = json.loads(out)
    assert status == 0 and report["feasible"] and report["suggestion"] is None and "feasible" in report["suggestion_reason"]


@pytest.fixture(scope="module")
def sideboard():
    """``container_sideboard`` (Fig. 5): its planner and the search's answer from its start."""
    scenario = load_scenario("container_sideboard")
    planner = PlanningSubsystem(scenario)
    q_start = planner.model.plant.GetDefaultPositions()
    return scenario, planner, planner.suggest("container", q_start, budget_s=BUDGET_S)


@pytest.mark.slow
def test_container_sideboard_is_refused_for_the_sideboard_and_suggests_the_shelf_s_open_side():
    """The bottle behind the sideboard (Fig. 5): refused from the start, the sideboard named; the
    search finds a pose to the left, in front of the shelf's open side, from which A1-A2 pass."""
    status, out, _ = run_cli(["check", "container_sideboard", "--suggest", "--json"])
    report = json.loads(out)
    assert status == 0 and not report["feasible"]
    assert report["reason"]["kind"] == "collision" and "shelf::sideboard" in report["reason"]["bodies"]
    s = report["suggestion"]
    assert s is not None and report["suggestion_reason"] is None, report["suggestion_reason"]
    assert s["distance_m"] <= 0.3 and s["offset_xyz"][1] > 0.05  # to the left: around the sideboard's front edge


@pytest.mark.slow
def test_the_sideboard_s_suggestion_rechecked_by_a1_a2_is_feasible(sideboard):
    _, planner, result = sideboard
    assert result.suggestion is not None, result.reason
    q = planner.model.plant.GetDefaultPositions().copy()
    q[planner.model.handles.arm_position_indices] = result.suggestion.q
    assert check_feasibility(planner.connector, planner.tasks()["container"], q).feasible


@pytest.mark.slow
def test_simulating_from_the_sideboard_s_suggestion_completes_the_task(sideboard):
    """A scenario whose start is the suggestion's configuration: checked, activated and completed
    there (the closed loop with contact)."""
    scenario, _, result = sideboard
    report = simulate_at(scenario, "container", result.suggestion.q, name="container_sideboard")
    assert report.feasible and report.activated and report.success, (report.reason, report.states)
    assert report.states[-1] == "completed" and report.details["collision"] is None


@pytest.mark.slow
def test_the_jaco2_sideboard_is_refused_from_its_start_and_completed_from_its_suggestion():
    scenario = load_scenario("container_sideboard_jaco2")
    planner = PlanningSubsystem(scenario)
    q_start = planner.model.plant.GetDefaultPositions()
    refused = planner.plan_from_start()
    assert not refused.feasible and "shelf::sideboard" in refused.reason.bodies
    result = planner.suggest("container", q_start, budget_s=BUDGET_S)
    assert result.suggestion is not None, result.reason
    report = simulate_at(scenario, "container", result.suggestion.q, name="container_sideboard_jaco2")
    assert report.activated and report.success, (report.reason, report.states)


def test_stratified_samples_put_one_sample_in_each_stratum_of_every_free_row():
    tsr = TaskSpaceRegion(RigidTransform(), np.array([[0, 0], [-0.1, 0.3], [0, 0], [0, 0], [0, 0], [-2 * np.pi, 2 * np.pi]]), [RigidTransform()])
    samples = np.array(stratified_samples(tsr, 8, np.random.default_rng(3)))
    assert samples.shape == (8, 6) and all(tsr.contains(b) for b in samples)
    np.testing.assert_array_equal(samples[:, [0, 2, 3, 4]], 0.0)
    assert sorted(np.floor((samples[:, 1] + 0.1) / 0.05).astype(int)) == list(range(8))
    # The yaw spans two turns: stratified over one turn from its lower bound (poses repeat).
    assert sorted(np.floor((samples[:, 5] + 2 * np.pi) / (np.pi / 4)).astype(int)) == list(range(8))
    again = np.array(stratified_samples(tsr, 8, np.random.default_rng(3)))
    np.testing.assert_array_equal(samples, again)


def test_the_user_side_turns_the_hand_toward_the_nearest_feasible_entry_and_drops_near_duplicates():
    X_cur = RigidTransform()
    R_refused = RotationMatrix.MakeZRotation(0.08)  # half-way: 0.04 rad, the current orientation again
    near = RigidTransform(RotationMatrix.MakeZRotation(1.2), [0.1, 0, 0])
    far = RigidTransform(RotationMatrix.MakeZRotation(-1.0), [0.3, 0, 0])
    rotations = user_side_rotations(X_cur, R_refused, [far, near])
    assert len(rotations) == 2 and rotations[0].IsExactlyIdentity()
    np.testing.assert_allclose(rotations[1].matrix(), near.rotation().matrix(), atol=1e-12)
    assert len(user_side_rotations(X_cur, R_refused, [])) == 1
    assert len(user_side_rotations(X_cur, RotationMatrix.MakeZRotation(0.2), [])) == 2  # half-way: 0.1 rad


@pytest.mark.parametrize("radius", ["0", "-0.1", "nan", "3", "abc"])
def test_a_bad_radius_is_one_line_and_status_2(radius):
    status, out, err = run_cli(["check", "mug_table", "--suggest", "--radius", radius])
    assert status == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "--radius" in err


@pytest.mark.slow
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

    from sct_drake.station import visualization

    meshcat = Meshcat(MeshcatParams(port=0))
    (_, q_full, _), result = mug_refusals[0], mug_suggestions[0]
    visualization.draw_suggestion(meshcat, mug_bench.model, q_full, result.suggestion.q)
    assert meshcat.HasPath("/drake/explanation/suggestion/ghost")
    assert meshcat.HasPath("/drake/explanation/suggestion/arrow/head") == (result.suggestion.displacement_m > 0.01)


def test_in_a_replay_the_suggestion_is_shown_from_its_offer_and_hidden_after_with_its_groups_left_visible(mug_bench, mug_refusals, mug_suggestions):
    from pydrake.geometry import Meshcat, MeshcatParams

    from sct_drake.apps.demo import hide_from
    from sct_drake.station import visualization

    class Recorded:
        """A Meshcat whose recording's visibility keyframes are noted."""

        def __init__(self):
            self.meshcat = Meshcat(MeshcatParams(host="127.0.0.1", port=0))
            self.meshcat.StartRecording()
            self.keys = []  # (time, path, visible)
            recording = self.meshcat.get_mutable_recording()
            outer = self

            class Animation:
                def frame(self, t):
                    return recording.frame(t)

                def start_time(self):
                    return recording.start_time()

                def SetProperty(self, frame, path, name, value):
                    outer.keys.append((frame, path, value))
                    recording.SetProperty(frame, path, name, value)

            self.animation = Animation()

        def get_mutable_recording(self):
            return self.animation

        def __getattr__(self, name):
            return getattr(self.meshcat, name)

    recorded = Recorded()
    (_, q_full, _), result = mug_refusals[0], mug_suggestions[0]
    nodes = visualization.draw_suggestion(recorded, mug_bench.model, q_full, result.suggestion.q, time_s=1.0)
    hide_from(recorded, nodes, 2.0)
    assert nodes and all(node.split("/")[-1] not in ("ghost", "arrow") for node in nodes)  # leaves, not their groups
    paths = {path for _, path, _ in recorded.keys}
    assert not any(path.endswith(("/ghost", "/arrow")) for path in paths)  # a group's keyframe would hold for the whole replay
    for node in nodes:
        keys = sorted((frame, value) for frame, path, value in recorded.keys if path == f"/drake/{node}")
        first, shown, hidden = keys[0], keys[1], keys[2]
        assert (first[1], shown[1], hidden[1]) == (False, True, False) and first[0] < shown[0] < hidden[0]
