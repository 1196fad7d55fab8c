"""The mug trials' start configurations (sec. VI-B): every activation pose of the sweep gets one,
reached as if driven there from its start; a trial that comes to rest short of its goal ends there."""

import dataclasses
import json

import numpy as np
import pytest

from sct_drake.experiments.table1 import trial
from sct_drake.planning.model import PlanningModel


@pytest.fixture(scope="module")
def mug_starts():
    starts = {}
    for spec in trial.mug_specs(20, starts=("good", "near_limit")):
        model = PlanningModel(trial._scenario_for(spec))
        X, q = trial._draw_start(spec, model, np.random.default_rng(spec.seed))
        starts[spec.trial_id] = (spec, model, X, q)
    return starts


def test_mug_sweep_follows_the_paper_one_fixed_start_at_20_activation_positions():
    specs = trial.mug_specs(20)
    assert len(specs) == 20 and len({s.trial_id for s in specs}) == 20
    assert {s.start for s in specs} == {"near_limit"}
    assert len({s.activation_offset for s in specs}) == 20
    assert [s.activation_offset for s in specs[:10]] == [tuple(o) for o in trial.MUG_OFFSETS]


def test_mug_offsets_beyond_the_listed_ones_stay_in_their_box_and_repeat_with_the_seed():
    box = np.array(trial.MUG_OFFSETS)
    drawn = np.array(trial.mug_offsets(40, seed=3)[len(box) :])
    assert len(drawn) == 40 - len(box)
    assert (drawn >= box.min(axis=0) - 1e-9).all() and (drawn <= box.max(axis=0) + 1e-9).all()
    assert trial.mug_offsets(40, seed=3) == trial.mug_offsets(40, seed=3) != trial.mug_offsets(40, seed=4)


def test_the_paired_mug_protocol_puts_both_starts_at_each_position():
    specs = trial.mug_specs(20, starts=("good", "near_limit"))
    for start in ("good", "near_limit"):
        offsets = [s.activation_offset for s in specs if s.start == start]
        assert offsets == [tuple(o) for o in trial.MUG_OFFSETS]


def test_the_mug_sweep_passes_over_positions_the_arm_cannot_be_driven_to_and_keeps_the_others_as_drawn(monkeypatch):
    out_of_reach = {"near_limit_01", "near_limit_03"}
    probed = []

    def probe(spec, model, rng, **_):
        probed.append((spec.trial_id, rng.integers(1 << 30)))
        return (None, None) if spec.trial_id in out_of_reach else ("X", np.zeros(8))

    monkeypatch.setattr(trial, "PlanningModel", lambda scenario: None)
    monkeypatch.setattr(trial, "_draw_start", probe)
    kept = trial.reachable_mug_specs(4, seed=2)
    drawn = {s.trial_id: s for s in trial.mug_specs(12, seed=2)}
    assert [s.trial_id for s in kept] == ["near_limit_00", "near_limit_02", "near_limit_04", "near_limit_05"]
    assert all(s == drawn[s.trial_id] for s in kept)  # the same ids, seeds and positions as mug_specs
    # Each probe used the trial's own random stream (what run_trial draws the start with).
    assert [r for _, r in probed] == [np.random.default_rng(drawn[t].seed).integers(1 << 30) for t, _ in probed]
    # Too many out of reach: at most max_candidates are probed, and fewer trials come back.
    out_of_reach.update(f"near_limit_{k:02d}" for k in range(4, 12))
    assert [s.trial_id for s in trial.reachable_mug_specs(4, seed=2, max_candidates=6)] == ["near_limit_00", "near_limit_02"]


def test_an_unknown_mug_start_is_refused_naming_it():
    from sct_drake.errors import OptionError

    with pytest.raises(OptionError, match="'good' or 'near_limit'.*'bad'"):
        trial.mug_specs(4, starts=("bad",))


@pytest.mark.slow
def test_every_mug_activation_pose_gets_a_collision_free_start_that_puts_the_ee_there(mug_starts):
    for trial_id, (_spec, model, X, q) in mug_starts.items():
        assert q is not None, trial_id
        q_full = model.plant.GetDefaultPositions()
        q_full[model.handles.arm_position_indices] = q
        model.set_positions(q_full)
        X_q = model.handles.end_effector_frame.CalcPoseInWorld(model.plant_context)
        assert np.linalg.norm(X_q.translation() - X.translation()) < 1e-3, trial_id
        assert not model.robot_contacts(), trial_id
        lower, upper = model.handles.arm_position_limits()
        assert ((q >= lower - 1e-9) & (q <= upper + 1e-9)).all(), trial_id


def test_near_limit_starts_keep_the_elbow_near_its_limit_and_start_at_the_seed_itself(mug_starts):
    seed = np.array(trial.MUG_NEAR_LIMIT_SEED)
    near = {spec.trial_id: (spec, q) for spec, _, _, q in mug_starts.values() if spec.start == "near_limit"}
    assert len(near) == 10
    lower, _ = next(iter(mug_starts.values()))[1].handles.arm_position_limits()
    for trial_id, (_, q) in near.items():
        assert q[4] - lower[4] < 0.6, trial_id  # the elbow stays bent toward its lower limit
    # the nominal activation pose is the seed's own EE pose: no drive, the seed itself
    assert np.abs(near["near_limit_00"][1] - seed).max() < 1e-3
    # most starts stay in the seed's branch (the others: the drive from the seed hits the torso wall)
    assert sum(np.abs(q - seed).max() < 1.0 for _, q in near.values()) >= 5


def test_the_near_limit_start_satisfies_the_rule_of_its_search():
    from sct_drake.experiments.table1 import mug_starts
    from sct_drake.scene.scenario import load_scenario

    start = mug_starts.describe_start(PlanningModel(load_scenario("mug_table")), np.array(trial.MUG_NEAR_LIMIT_SEED))
    assert start is not None  # collision-free
    assert start.wall_distance_m <= mug_starts.WALL_M and start.limit_distance_rad <= mug_starts.LIMIT_RAD


@pytest.mark.slow
def test_a_trial_that_comes_to_rest_short_of_its_goal_ends_there_with_the_verdict_of_the_full_time_limit():
    # A Drawer-V trial of seed 0 whose arm stops short of the approach's via point 4.2 s in.
    from sct_drake.apps.simulation import RunOptions, run_simulation
    from sct_drake.experiments.table1.trial import AT_REST_END_S, TIME_LIMIT_S, TrialSpec, _scenario_for, run_trial
    from sct_drake.planning import PlanningSubsystem

    spec = TrialSpec("drawer-v", "x+0.00_y0.60_z0.10_k1", 38, "drawer_v", (0.65, -0.4, 0.62), (0.0, 0.6, 0.1))
    row = run_trial(spec)
    assert row["valid"] and row["failed"] and "at rest from" in row["ground_truth_reason"]
    assert row["sim_time_s"] < TIME_LIMIT_S / 2
    # The same start run to the time limit: nothing moved after the rest, the same states, no completion.
    scenario = _scenario_for(spec, json.loads(row["start_configuration"]))
    planner = PlanningSubsystem(scenario)
    watch = RunOptions(activation="always", time_limit=TIME_LIMIT_S, check_interval=0.05, stop_on_collision=True)
    full = run_simulation(scenario, watch, planner=planner)
    assert full.sim_time_s == pytest.approx(TIME_LIMIT_S) and not full.details["completed"] and full.details["at_rest_s"] is None
    assert " > ".join(full.states) == row["states"] and full.details["stuck_in"] == row["states"].split(" > ")[-1]
    rested = run_simulation(scenario, dataclasses.replace(watch, end_at_rest_s=AT_REST_END_S), planner=planner)
    assert rested.details["at_rest_s"] is not None and rested.sim_time_s == pytest.approx(rested.details["at_rest_s"] + AT_REST_END_S, abs=0.051)


def test_a_ground_truth_that_never_activated_says_so_not_stuck_in_none():
    from sct_drake.experiments.table1.trial import _stuck

    assert _stuck({"stuck_in": None}) == "never activated (held in default mode)"
    assert _stuck({"stuck_in": "grasp"}) == "no transition from grasp"
