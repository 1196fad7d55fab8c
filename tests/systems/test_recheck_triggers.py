"""What triggers a re-check: moves of objects and obstacles; the fixed rate only in a
scene with obstacles (or when asked for); never the task's own object once grasped."""

import pytest
from test_recheck import BlockablePlanner, _machine

from sct_drake.planning import PlanningSubsystem
from sct_drake.planning.remaining import handled
from sct_drake.scene.scenario import load_scenario
from sct_drake.systems import Mode


@pytest.fixture(scope="module")
def mug_planner():
    return PlanningSubsystem(load_scenario("mug_table"))


def test_without_obstacles_an_active_task_is_not_rechecked_while_nothing_moves(mug_planner):
    planner = BlockablePlanner(mug_planner)
    machine = _machine(planner, recheck_period_s=0.2, recheck_delay_s=0.0)
    assert machine.step().mode is Mode.ACTIVE
    machine.set_inputs(axes=[1.0, 0.0, 0.0])
    machine.step(40)  # 0.8 s: four periods
    assert planner.rechecks == 0


def test_without_obstacles_a_pushed_object_triggers_a_recheck(mug_planner):
    planner = BlockablePlanner(mug_planner)
    machine = _machine(planner, recheck_period_s=0.2, recheck_delay_s=0.0)
    assert machine.step().mode is Mode.ACTIVE
    handles = mug_planner.model.handles
    mug = handles.objects["mug"]
    q = machine.q_start.copy()
    start = mug_planner.model.plant.GetBodyIndices(mug)[0]
    positions = mug_planner.model.plant.get_body(start).floating_positions_start()
    q[positions + 4] += 0.03  # the mug pushed 3 cm along x (quaternion first, then xyz)
    machine.set_inputs(q=q)
    machine.step(2)
    assert planner.rechecks == 1


def test_with_periodic_rechecks_asked_for_they_come_at_the_period(mug_planner):
    planner = BlockablePlanner(mug_planner)
    machine = _machine(planner, recheck_period_s=0.2, recheck_delay_s=0.0, recheck_periodic=True)
    assert machine.step().mode is Mode.ACTIVE
    machine.step(40)
    assert 3 <= planner.rechecks <= 5


def test_the_task_object_counts_as_handled_from_the_grasp_to_the_end(mug_planner):
    result = mug_planner.plan_from_start()
    sct = result.sct
    closed = [k for k, state in enumerate(sct.states) if state.template.hand == "closed"]
    assert closed, "the mug task closes the hand"
    first = closed[0]
    assert not any(handled(sct, k) for k in range(first))
    assert all(handled(sct, k) for k in range(first, len(sct.states)))
