"""Re-checks while an SCT is active: a failing re-check pauses the SCT (the commanded
pose holds), a passing one resumes it; the grasped object is no obstacle; the planner sees a
moving obstacle where it is and where it will be; --no-recheck is the counterfactual."""

from dataclasses import dataclass, replace

import numpy as np
import pytest
from machine_harness import Machine
from pydrake.math import RigidTransform

from sct_drake.planning import PlanningSubsystem
from sct_drake.scene.scenario import load_scenario, with_state_machine
from sct_drake.scene.settings import StateMachineSettings
from sct_drake.systems import Mode, SharedControlStateMachine


@dataclass
class Verdict:
    feasible: bool
    sct: object = None

    def to_json(self):
        reason = None if self.feasible else {"kind": "collision", "detail": "edan::edan_hand penetrates forearm::forearm by 5 mm", "bodies": []}
        return {"task": "mug", "feasible": self.feasible, "failed_via": None if self.feasible else "entry", "reason": reason, "time_s": 0.001}


class BlockablePlanner:
    """The mug_table planner, whose re-checks fail while ``blocked`` (a fake obstacle)."""

    def __init__(self, planner):
        self._planner, self.blocked, self.rechecks = planner, False, 0

    def recheck(self, sct, state_index, b, q_full, **kwargs):
        self.rechecks += 1
        return Verdict(not self.blocked)

    def __getattr__(self, name):
        return getattr(self._planner, name)


@pytest.fixture(scope="module")
def mug_planner():
    return PlanningSubsystem(load_scenario("mug_table"))


def _machine(planner, **settings):
    handles = planner.model.handles
    X = handles.end_effector_frame.CalcPoseInWorld(planner.model.plant_context)
    fsm = SharedControlStateMachine(planner, handles, initial_pose=X, settings=replace(StateMachineSettings(), **settings))
    return Machine(planner._planner if isinstance(planner, BlockablePlanner) else planner, fsm=fsm)


def test_a_failing_recheck_pauses_the_sct_the_command_holds_and_a_passing_one_resumes_it(mug_planner):
    planner = BlockablePlanner(mug_planner)
    machine = _machine(planner, recheck_period_s=0.2, recheck_delay_s=0.04, recheck_periodic=True)
    assert machine.step().mode is Mode.ACTIVE
    machine.set_inputs(axes=[1.0, 0.0, 0.0])
    moving = machine.step(3)
    assert moving.progress > 0.0 and moving.recheck.paused is None
    planner.blocked = True  # an obstacle enters the path
    paused = machine.step(15)  # a re-check at most 0.2 s later, its verdict 0.04 s after that
    assert paused.recheck.paused is not None and paused.recheck.pauses == 1 and paused.mode is Mode.ACTIVE
    held = machine.step(10)
    assert held.progress == paused.progress and held.X_command.IsExactlyEqualTo(paused.X_command)
    status = machine.output("status")
    assert status["paused"]["reason"]["kind"] == "collision" and status["rechecks"]["pauses"] == 1
    planner.blocked = False  # it left
    resumed = machine.step(15)
    assert resumed.recheck.paused is None and resumed.recheck.resumes == 1 and resumed.progress > held.progress
    assert resumed.recheck.paused_s > 0.0 and planner.rechecks >= 4


def test_the_abort_button_ends_a_paused_task(mug_planner):
    planner = BlockablePlanner(mug_planner)
    planner.blocked = True
    machine = _machine(planner, recheck_period_s=0.2, recheck_delay_s=0.0, recheck_periodic=True)
    machine.step(15)
    assert machine.state().recheck.paused is not None
    machine.set_inputs(abort=1.0)
    aborted = machine.step()
    assert aborted.mode is Mode.DEFAULT and aborted.recheck.paused is None and aborted.visited[-1] == "aborted"


def test_no_recheck_runs_when_rechecks_are_off_or_activation_is_the_ground_truth_s(mug_planner):
    planner = BlockablePlanner(mug_planner)
    planner.blocked = True
    machine = _machine(planner, recheck=False)
    machine.set_inputs(axes=[1.0, 0.0, 0.0])
    state = machine.step(20)
    assert state.recheck.paused is None and planner.rechecks == 0 and state.progress > 0.0
    fsm = SharedControlStateMachine(planner, mug_planner.model.handles, activation="always")
    assert fsm._rechecker is None


@pytest.fixture(scope="module")
def crossing_planner():
    return PlanningSubsystem(load_scenario("mug_table_crossing"))


def _with_forearm(planner, xyz, v_y=0.0):
    plant = planner.model.plant
    context = plant.CreateDefaultContext()
    body = plant.get_body(plant.GetBodyIndices(planner.model.handles.obstacles["forearm"])[0])
    plant.SetFreeBodyPose(context, body, RigidTransform(plant.GetFreeBodyPose(context, body).rotation(), xyz))
    v = np.zeros(plant.num_velocities())
    v[body.floating_velocities_start_in_v() + 4] = v_y
    return plant.GetPositions(context), v


class RefusingPlanner:
    """The mug_table_crossing planner, whose activation checks refuse while ``blocked`` (the
    forearm in the way); ``plans`` counts the requests."""

    def __init__(self, planner):
        self._planner, self.blocked, self.plans = planner, True, 0

    def plan(self, task_id, q_full, **kwargs):
        self.plans += 1
        return Refusal() if self.blocked else self._planner.plan(task_id, q_full, **kwargs)

    def __getattr__(self, name):
        return getattr(self._planner, name)


@dataclass
class Refusal:
    sct: object = None
    feasible: bool = False

    def to_json(self):
        return {
            "feasible": False,
            "failed_step": "A1",
            "reason": {"kind": "collision", "detail": "edan::edan_hand penetrates forearm::forearm", "bodies": ["forearm::forearm"]},
        }


def test_a_task_refused_for_an_obstacle_is_asked_again_once_the_obstacle_moved_more_than_a_centimetre(crossing_planner):
    planner = RefusingPlanner(crossing_planner)
    handles = crossing_planner.model.handles
    near_mug = load_scenario("mug_table").robot.start_configuration  # within the activation distance

    def scene(forearm_xyz):
        q = _with_forearm(crossing_planner, forearm_xyz)[0]
        q[handles.arm_position_indices] = near_mug
        return q

    machine = Machine(crossing_planner, fsm=SharedControlStateMachine(planner, handles), q=scene([0.85, -0.62, 0.83]))
    refused = machine.step()
    assert refused.mode is Mode.DEFAULT and refused.reason["bodies"] == ["forearm::forearm"] and planner.plans == 1
    machine.set_inputs(q=scene([0.85, -0.615, 0.83]))  # 5 mm: the same scene
    assert machine.step(3).mode is Mode.DEFAULT and planner.plans == 1
    machine.set_inputs(q=scene([0.85, -0.605, 0.83]))  # 15 mm from the refusal
    assert machine.step().mode is Mode.DEFAULT and planner.plans == 2  # refused again, now remembered here
    assert machine.step(3).mode is Mode.DEFAULT and planner.plans == 2
    planner.blocked = False  # it left: the next move of more than 1 cm asks again, and the task activates
    machine.set_inputs(q=scene([0.85, -0.95, 0.83]))
    activated = machine.step()
    assert planner.plans == 3 and activated.mode is Mode.ACTIVE and activated.reason is None


def test_the_recheck_sees_the_obstacle_where_it_is_and_where_it_will_be(crossing_planner):
    q_far, v = _with_forearm(crossing_planner, [0.85, -0.95, 0.83])
    sct = crossing_planner.plan("mug", q_far, narrow=True).sct
    assert crossing_planner.recheck(sct, 0, sct.b_entry, q_far, v_full=v, margin_m=0.02, horizon_s=1.0).feasible
    q_in, v = _with_forearm(crossing_planner, [0.85, -0.62, 0.83])
    blocked = crossing_planner.recheck(sct, 0, sct.b_entry, q_in, v_full=v, margin_m=0.02, horizon_s=1.0)
    assert not blocked.feasible and "forearm::forearm" in blocked.reason.bodies
    q_coming, v = _with_forearm(crossing_planner, [0.85, -0.80, 0.83], v_y=0.1)
    coming = crossing_planner.recheck(sct, 0, sct.b_entry, q_coming, v_full=v, margin_m=0.02, horizon_s=1.0)
    assert not coming.feasible and "where it will be" in coming.reason.detail
    assert crossing_planner.recheck(sct, 0, sct.b_entry, q_coming, v_full=v, margin_m=0.02, horizon_s=0.0).feasible


def test_the_grasped_object_moving_with_the_hand_does_not_fail_a_recheck_nor_count_as_moved(mug_planner):
    q = mug_planner.model.plant.GetDefaultPositions()
    plan = mug_planner.plan("mug", q)
    sct = plan.sct
    lift = sct.state_names.index("lift")
    handles, plant = mug_planner.model.handles, mug_planner.model.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    q_arm = plan.feasibility.via_q[2]  # the arm at the grasp
    plant.SetPositions(context, handles.robot, plant.GetPositions(context, handles.robot))
    q_grasp = plant.GetPositions(context)
    q_grasp[handles.arm_position_indices] = q_arm
    q_grasp[handles.hand_position_indices] = handles.scenario.robot.hand_closed
    plant.SetPositions(context, q_grasp)
    mug = plant.get_body(plant.GetBodyIndices(handles.objects["mug"])[0])
    X_mug = plant.GetFreeBodyPose(context, mug)
    plant.SetFreeBodyPose(context, mug, RigidTransform(X_mug.rotation(), X_mug.translation() + [0.0, 0.0, 0.03]))  # carried up
    verdict = mug_planner.recheck(sct, lift, sct.b_entry, plant.GetPositions(context), margin_m=0.02, horizon_s=1.0)
    assert verdict.feasible and verdict.sct is None and verdict.moved_m == 0.0
    fsm = SharedControlStateMachine(mug_planner, handles)
    state = replace(fsm.machine_state(fsm.CreateDefaultContext()), mode=Mode.ACTIVE, sct=sct, state_index=lift)
    watched = dict(fsm._rechecker.watched(context, handles, state))
    assert "mug" not in watched and "table" in watched


@pytest.mark.slow
def test_the_crossing_pauses_the_arm_before_the_forearm_and_completes_after_it_left_and_without_rechecks_it_collides():
    from sct_drake.apps.simulation import RunOptions, run_simulation

    scenario = load_scenario("mug_table_crossing")
    rechecked = run_simulation(scenario, RunOptions(name="mug_table_crossing"))
    assert rechecked.success and rechecked.contacts["obstacle_checks"] == 0
    assert rechecked.rechecks["pauses"] >= 1 and rechecked.rechecks["resumes"] >= 1
    blind = run_simulation(with_state_machine(scenario, recheck=False), RunOptions(name="mug_table_crossing"))
    assert blind.contacts["obstacle_checks"] > 0 and blind.rechecks is None
