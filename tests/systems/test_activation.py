"""Fast activation (the paper's sec. VI-D future work): the SCT starts on the path A1-A2 found, the
refined region replaces it later without a jump; deferred (deterministic), background (a worker
with its own planner) and synchronous policies."""

import time
from dataclasses import replace

import numpy as np
import pytest
from machine_harness import Machine

from sct_drake.planning import PlanningSubsystem
from sct_drake.scene.scenario import load_scenario
from sct_drake.scene.settings import StateMachineSettings
from sct_drake.systems import Mode, SharedControlStateMachine
from sct_drake.systems.activation import record_update_time, update_time_summary


@pytest.fixture(scope="module")
def mug_planner():
    return PlanningSubsystem(load_scenario("mug_table"))


def _machine(planner, policy, **kwargs):
    settings = replace(StateMachineSettings(), refinement=policy, **kwargs)
    handles = planner.model.handles
    X = handles.end_effector_frame.CalcPoseInWorld(planner.model.plant_context)
    worker = PlanningSubsystem(load_scenario("mug_table")) if policy == "background" else None
    return Machine(planner, fsm=SharedControlStateMachine(planner, handles, initial_pose=X, settings=settings, worker_planner=worker))


def _widths(sct) -> np.ndarray:
    return sct.tsr.bounds[:, 1] - sct.tsr.bounds[:, 0]


def test_deferred_activates_on_the_narrow_region_and_swaps_in_the_refined_one_after_the_delay(mug_planner):
    machine = _machine(mug_planner, "deferred", refinement_delay_s=0.1)
    state = machine.step()
    assert state.mode is Mode.ACTIVE and np.all(_widths(state.sct) == 0.0) and state.pending is not None
    assert machine.plans()[-1].narrow and machine.plans()[-1].refinement is None
    np.testing.assert_array_equal(state.b, state.sct.b_entry)
    # Updates every 20 ms: the refined region comes into force at the first one at or after 0.1 s.
    narrow = [machine.step() for _ in range(4)]
    assert all(s.pending is not None for s in narrow)
    swapped = machine.step()
    assert swapped.pending is None and np.any(_widths(swapped.sct) > 0.0)
    assert swapped.refinement_ready_s == pytest.approx(0.1)
    plan = machine.plans()[-1]
    assert not plan.narrow and plan.refinement is not None and len(machine.plans()) == 1
    np.testing.assert_array_equal(plan.refinement.bounds, mug_planner.plan("mug", machine.q_start).refinement.bounds)


def test_at_the_swap_the_commanded_pose_is_inside_both_the_narrow_and_the_refined_constraint(mug_planner):
    machine = _machine(mug_planner, "deferred", refinement_delay_s=0.1)
    machine.step()
    machine.set_inputs(axes=[1.0, 0.7, -0.4])  # progress forward; the free-row axes have no row in the narrow region
    before = machine.step(4)
    narrow_constraint = machine.fsm.active_state(before).constraint
    after = machine.step()
    refined_constraint = machine.fsm.active_state(after).constraint
    assert after.pending is None and before.pending is not None
    X_before = before.X_command
    assert narrow_constraint.contains(X_before, tolerance=1e-9) and refined_constraint.contains(X_before, tolerance=1e-9)
    # Jumping from the narrow to the refined command is one update's progress, not a jump.
    step = np.linalg.norm(after.X_command.translation() - X_before.translation())
    assert step <= machine.fsm.max_linear_speed * machine.fsm.period + 1e-9


def test_in_a_later_state_the_swap_keeps_the_state_its_coordinates_and_its_progress(mug_planner):
    machine = _machine(mug_planner, "deferred", refinement_delay_s=0.1)
    state = machine.step()
    machine.fsm.set_machine_state(machine.context, replace(state, state_index=2, progress=0.4))
    before = machine.step(4)
    after = machine.step()
    assert (after.state_index, after.progress, after.b) == (before.state_index, before.progress, before.b)
    assert machine.fsm.active_state(after).constraint.contains(before.X_command, tolerance=1e-9)


def test_a_refinement_that_arrives_after_the_task_ended_is_dropped(mug_planner):
    machine = _machine(mug_planner, "deferred", refinement_delay_s=0.1)
    machine.step()
    machine.set_inputs(abort=1.0)
    aborted = machine.step()
    assert aborted.mode is Mode.DEFAULT
    later = machine.step(6)
    assert later.pending is None and later.mode is Mode.DEFAULT and machine.plans()[-1].narrow


def test_synchronous_activates_on_the_refined_region_at_once(mug_planner):
    machine = _machine(mug_planner, "synchronous")
    state = machine.step()
    assert state.mode is Mode.ACTIVE and state.pending is None and np.any(_widths(state.sct) > 0.0)
    assert state.refinement_ready_s == 0.0 and machine.plans()[-1].refinement is not None


def test_background_activates_at_once_and_the_worker_s_refinement_arrives_in_a_later_update(mug_planner):
    machine = _machine(mug_planner, "background")
    state = machine.step()
    assert state.mode is Mode.ACTIVE and np.all(_widths(state.sct) == 0.0)
    assert state.pending is not None and state.pending.future is not None
    deadline = time.monotonic() + 60.0
    while machine.state().pending is not None:
        assert time.monotonic() < deadline, "the worker never delivered"
        machine.step()
    swapped = machine.state()
    assert np.any(_widths(swapped.sct) > 0.0) and swapped.refinement_ready_s > 0.0
    np.testing.assert_array_equal(machine.plans()[-1].refinement.bounds, mug_planner.plan("mug", machine.q_start).refinement.bounds)


def test_the_update_time_summary_reads_percentiles_from_the_histogram():
    histogram, maximum = (), 0.0
    for elapsed in [0.5] * 98 + [3.0, 40.0]:
        histogram, maximum = record_update_time(histogram, maximum, elapsed)
    summary = update_time_summary(histogram, maximum)
    assert summary["max"] == 40.0
    assert 0.5 <= summary["p50"] <= 0.5 * 1.1 + 1e-12
    assert 0.5 <= summary["p99"] <= 3.0 * 1.1
    assert update_time_summary((), 0.0) is None
