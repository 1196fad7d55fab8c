"""Layered verdicts (sec. VI-D): a kinematic failure close to passing is confirmed on the
controller's path before the task is refused; a clear one is refused at once; the result says
which layer decided."""

import json

import numpy as np
import pytest

from sct_drake.experiments.table1 import trial
from sct_drake.planning import PlanningSubsystem, Reason
from sct_drake.planning.connect import MIN_MANIPULABILITY
from sct_drake.planning.feasibility import CONFIRM_DEVIATION_M, CONFIRM_PENETRATION_M, Margins, check_feasibility, marginal
from sct_drake.planning.model import PlanningModel
from sct_drake.scene.scenario import load_scenario


@pytest.mark.parametrize(
    "reason, expected",
    [
        (Reason("collision", "", [], 0.003), True),
        (Reason("collision", "", [], CONFIRM_PENETRATION_M + 1e-4), False),  # deep: clear
        (Reason("joint_limit", "", [], 0.03), True),
        (Reason("unreachable", "", [], CONFIRM_DEVIATION_M + 0.01), False),
        (Reason("singularity", "", [], 0.6 * MIN_MANIPULABILITY), True),
        (Reason("singularity", "", [], 0.2 * MIN_MANIPULABILITY), False),
        (Reason("unreachable", "the goal is 1.4 m from the shoulder", []), False),  # beyond reach: no measure, clear
        (Reason("no_hand", "", []), False),
        (None, False),
    ],
)
def test_a_failure_is_marginal_only_within_its_kind_s_margin(reason, expected):
    assert marginal(reason) is expected


def test_a_clear_refusal_is_decided_by_the_kinematic_layer_and_says_so_in_check_s_json():
    result = PlanningSubsystem(load_scenario("container_sideboard")).plan_from_start()
    report = result.to_json()
    assert not result.feasible and report["decided_by"] in ("kinematic", "controller")
    assert json.loads(json.dumps(report))["decided_by"] == report["decided_by"]
    feasible = PlanningSubsystem(load_scenario("mug_table")).plan_from_start().to_json()
    assert feasible["feasible"] and feasible["decided_by"] == "kinematic"


@pytest.mark.slow
def test_a_marginal_kinematic_refusal_the_controller_passes_is_feasible_decided_by_the_controller():
    # A Drawer-V trial of the JACO2 sweep (cell x 0, y 0.40, z 1.00): the kinematic layer stops
    # at a singularity or a joint limit close to passing, the simulated robot completes the task.
    # The spec as drawer_v_specs(200, 0, scenario="drawer_v_jaco2") draws it (its seed: its index).
    spec = trial.TrialSpec("drawer-v", "x+0.00_y0.40_z1.00_k0", 4, "drawer_v_jaco2", (0.45, -0.4, 1.52), (0.0, 0.4, 1.0))
    model = PlanningModel(trial._scenario_for(spec))
    _, q_arm = trial._draw_start(spec, model, np.random.default_rng(spec.seed))
    assert q_arm is not None
    planner = PlanningSubsystem(trial._scenario_for(spec, q_arm))
    result = planner.plan(planner.default_task(), planner.model.plant.GetDefaultPositions(), refine_region=False)
    kinematic = result.feasibility
    assert kinematic.feasible and kinematic.decided_by == "controller", kinematic.reason


@pytest.mark.parametrize("reason", [Reason("collision", "", [], 0.3), Reason("joint_limit", "", [], 0.5), Reason("singularity", "", [], 1e-6)])
def test_the_study_s_margins_confirm_every_measured_failure_and_the_kinematic_margins_none(reason):
    assert marginal(reason, Margins.every_measured())
    assert not marginal(reason, Margins.kinematic_only())
    assert not marginal(Reason("unreachable", "beyond the reach", []), Margins.every_measured())  # no measure


def _drawer_v_start(trial_id, object_xyz, cell, q_arm):
    spec = trial.TrialSpec("drawer-v", trial_id, 0, "drawer_v", object_xyz, cell)
    return PlanningSubsystem(trial._scenario_for(spec, np.array(q_arm)))


def test_a_kinematic_path_riding_a_joint_limit_is_refused_when_the_controller_s_arm_stops_short():
    # Seed 2 of the Drawer-V sweep, x 0 y 0.80 z 0.40 (k3): the IK slides along a joint limit to
    # the entry; the simulated robot's joint stops there and its EE never reaches the entry
    # ("no transition from approach within 25 s"). The kinematic layer alone passed it.
    planner = _drawer_v_start(
        "x+0.00_y0.80_z0.40_k3", (0.85, -0.4, 0.92), (0.0, 0.8, 0.4), [-1.05088, 0.82234, 0.91977, 0.15324, 1.75658, -1.04502, -1.74482, 2.33232]
    )
    task = planner.tasks()[planner.default_task()]
    q_full = planner.model.plant.GetDefaultPositions()
    result = check_feasibility(planner.connector, task, q_full)
    assert not result.feasible and result.decided_by == "controller" and result.failed_step == "A1"
    assert result.reason.kind == "unreachable" and "controller's path" in result.reason.detail
    assert planner.connector.rides_limit(result.joint_path)


@pytest.mark.slow
def test_the_kinematic_reason_is_kept_where_the_controller_layer_decided():
    # Seed 2, x 0 y 0.60 z -0.20 (k0): refused kinematically at a joint limit close to passing;
    # the confirming rollout (the joint stopped at its limit, the rest of the arm pushed on) gets
    # there, and the simulated robot completed the task.
    planner = _drawer_v_start(
        "x+0.00_y0.60_z-0.20_k0", (0.65, -0.4, 0.32), (0.0, 0.6, -0.2), [-0.85796, 1.14585, 1.90628, -0.01632, 1.71628, 0.05381, -1.53374, 1.15388]
    )
    task = planner.tasks()[planner.default_task()]
    q_full = planner.model.plant.GetDefaultPositions()
    layered = check_feasibility(planner.connector, task, q_full)
    alone = check_feasibility(planner.connector, task, q_full, margins=Margins.kinematic_only())
    assert not alone.feasible and alone.decided_by == "kinematic" and marginal(alone.reason)
    assert layered.feasible and layered.decided_by == "controller"
    assert layered.kinematic_reason is not None and layered.kinematic_reason.kind == alone.reason.kind


def test_a_goal_no_shoulder_position_brings_within_reach_is_refused_before_any_path():
    planner = PlanningSubsystem(load_scenario("mug_table"))
    connector = planner.connector
    connector.set_configuration(planner.model.plant.GetDefaultPositions())
    far = connector.end_effector_pose().translation() + np.array([3.0, 0.0, 0.0])
    reason = connector.out_of_reach(far)
    assert reason is not None and reason.kind == "unreachable" and reason.measure is None
    assert connector.out_of_reach(connector.end_effector_pose().translation()) is None


def test_a_start_in_collision_is_refused_before_the_entry_is_sought_which_is_computed_when_asked():
    from sct_drake.experiments.table2.bench import TASKS, TaskBench

    bench = TaskBench(TASKS["mug"])
    connector = bench.planner.connector
    found = {}
    for draw in bench.draws(0):
        if draw.q_arm is None:
            continue
        q_full = bench.full_configuration(draw.q_arm)
        connector.set_configuration(q_full)
        found.setdefault(connector.check_configuration(draw.q_arm) is None, q_full)
        if len(found) == 2:
            break
    refused = check_feasibility(connector, bench.task, found[False])
    assert not refused.feasible and refused.failed_step == "A1" and refused.reason.kind == "collision" and refused.joint_path == []
    assert callable(refused._b_entry)  # not sought for the refusal
    np.testing.assert_array_equal(refused.b_entry, bench.task.tsr.closest(refused.X_activation))
    assert not callable(refused._b_entry) and refused.b_entry is refused.b_entry  # computed once
    checked = check_feasibility(connector, bench.task, found[True])
    assert isinstance(checked._b_entry, np.ndarray)  # a valid start: the entry was A1's target
    np.testing.assert_array_equal(checked.b_entry, bench.task.tsr.closest(checked.X_activation))
