"""Gains, speeds and tolerances as scenario data: defaults, overrides that reach the systems and the
planner, one-line errors naming the field; the Tolerances predicates; a state machine driven by
any object that satisfies the Planner protocol."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydrake.systems.analysis import Simulator

from sct_drake.planning import PlanningModel
from sct_drake.planning.rollout import ControllerRollout
from sct_drake.scene.joysticks import ExternalJoystick
from sct_drake.scene.plant import make_control_plant
from sct_drake.scene.scenario import ScenarioError, load_scenario, load_scenario_from_string
from sct_drake.scene.scenario import replace as replace_fields
from sct_drake.scene.settings import ControlSettings, HandGains, ImpedanceGains, StateMachineSettings, Tolerances
from sct_drake.station.diagram import MakeSharedControlDiagram
from sct_drake.systems import HandController, Planner, SharedControlStateMachine
from sct_drake.systems.hand import HAND_CLOSED, HAND_OPEN

MUG = load_scenario("mug_table").source


def _mug_with(control_yaml: str):
    text = open(MUG).read() + "\ncontrol:\n" + control_yaml
    return load_scenario_from_string(text, source=MUG)


def test_a_scenario_without_a_control_block_has_the_documented_defaults():
    scenario = load_scenario("mug_table")
    assert scenario.control == ControlSettings()
    # Stiffness and damping left to the robot (sct_drake.control.gains), the rest as documented.
    assert scenario.control.impedance.translational_stiffness is None and scenario.control.tolerances.transition_position_m == 0.02


def test_control_overrides_reach_the_controller_the_rollout_the_connector_and_the_state_machine():
    scenario = _mug_with(
        "  impedance: {translational_stiffness: 500.0, period: 0.002}\n  speeds: {max_linear_speed: 0.05}\n"
        "  state_machine: {retry_distance_m: 0.08}\n  tolerances: {path_deviation_m: 0.04}\n"
    )
    built = MakeSharedControlDiagram(replace_fields(scenario, joystick=ExternalJoystick()))
    impedance = built.diagram.GetSubsystemByName("impedance_controller")
    assert impedance.gains.translational_stiffness == 500.0 and impedance.gains.period == 0.002
    assert built.state_machine.settings.retry_distance_m == 0.08 and built.state_machine.max_linear_speed == 0.05
    assert built.interpolator.max_linear_speed == 0.05
    assert built.planner.connector.max_linear_speed == 0.05 and built.planner.connector.tolerances.path_deviation_m == 0.04
    rollout = ControllerRollout(scenario)
    assert rollout.law.gains.translational_stiffness == 500.0 and rollout.max_linear_speed == 0.05
    # A task's tolerances: the scenario's, with the template's transition pair.
    task = built.planner.tasks()["mug"]
    assert task.tolerances.path_deviation_m == 0.04 and task.tolerances.transition_position_m == task.template.position_tolerance


@pytest.mark.parametrize(
    "control_yaml, field",
    [
        ("  impedance: {translational_stiffness: -1.0}\n", "control.impedance.translational_stiffness"),
        ("  impedance: {period: 0.0}\n", "control.impedance.period"),
        ("  impedance: {max_discrete_damping: 2.5}\n", "control.impedance.max_discrete_damping"),
        ("  impedance: {model_period: 0.01}\n", "control.impedance.model_period"),  # not a multiple of 4 ms
        ("  impedance: {model_period: 0.002}\n", "control.impedance.model_period"),  # below the period
        ("  hand: {finger_stiffness: .nan}\n", "control.hand.finger_stiffness"),
        ("  speeds: {max_angular_speed: .inf}\n", "control.speeds.max_angular_speed"),
        ("  tolerances: {transition_position_m: 0.0}\n", "control.tolerances.transition_position_m"),
        ("  state_machine: {bogus: 1.0}\n", "bogus"),
    ],
)
def test_a_bad_control_value_is_a_one_line_error_naming_the_field(control_yaml, field):
    with pytest.raises(ScenarioError) as error:
        _mug_with(control_yaml)
    message = str(error.value)
    assert field in message and MUG in message and "\n" not in message


@given(st.floats(0.0, 0.1), st.floats(0.0, 0.5))
def test_tolerance_predicates_nest_convergence_inside_transition_inside_path_deviation(position, rotation):
    tolerances = Tolerances()
    if tolerances.converged(position, rotation):
        assert tolerances.at_goal(position, rotation)
    if tolerances.at_goal(position, rotation):
        assert tolerances.on_path(position, rotation)
    assert tolerances.at_goal(position, rotation) == (position <= 0.02 and rotation <= 0.15)


def test_the_hand_with_no_fingers_reports_its_command_at_once():
    text = open(MUG).read().replace("hand_joints: [edan_thumb_joint, edan_finger_a_joint, edan_finger_b_joint]", "hand_joints: []")
    for name in ("hand_open", "hand_closed", "hand_squeeze"):
        text = "\n".join(f"  {name}: []" if line.strip().startswith(f"{name}:") else line for line in text.splitlines())
    control = make_control_plant(load_scenario_from_string(text, source=MUG))
    hand = HandController(control)
    context = hand.CreateDefaultContext()
    hand.GetInputPort("hand_command").FixValue(context, [1.0])
    hand.GetInputPort("robot_state").FixValue(context, np.zeros(control.plant.num_positions() + control.plant.num_velocities()))
    simulator = Simulator(hand, context)
    simulator.AdvanceTo(1.5 * hand.gains.period)
    assert hand.GetOutputPort("finger_torques").Eval(context).size == 0
    assert hand.GetOutputPort("hand_state").Eval(context)[0] == HAND_CLOSED
    hand.GetInputPort("hand_command").FixValue(context, [0.0])
    simulator.AdvanceTo(2.5 * hand.gains.period)
    assert hand.GetOutputPort("hand_state").Eval(context)[0] == HAND_OPEN


class RefusingPlanner:
    """A planner of the protocol that refuses every task with one reason (no planning package)."""

    class Outcome:
        sct = None
        feasible = False

        def to_json(self):
            return {"reason": {"kind": "collision", "detail": "a test refusal", "bodies": []}, "failed_step": "A1"}

    def __init__(self, model: PlanningModel):
        self._tasks = model.tasks()
        self.calls = 0

    def plan(self, task_id, q_full, *, refine_region=True, instantiate_infeasible=False, narrow=False):
        self.calls += 1
        return self.Outcome()

    def refinement_for(self, narrow, q_full):
        raise AssertionError("a refused task is never refined")

    def tasks_at(self, q_full):
        return self._tasks

    def recheck(self, sct, state_index, b, q_full, *, v_full=None, margin_m=0.0, horizon_s=0.0):
        raise AssertionError("a refused task is never re-checked")


def test_the_state_machine_runs_on_any_planner_of_the_protocol():
    model = PlanningModel(load_scenario("mug_table"))
    planner = RefusingPlanner(model)
    assert isinstance(planner, Planner)
    fsm = SharedControlStateMachine(planner, model.handles, initial_pose=model.handles.end_effector_frame.CalcPoseInWorld(model.plant_context))
    context = fsm.CreateDefaultContext()
    plant = model.plant
    fsm.GetInputPort("plant_state").FixValue(context, np.concatenate([plant.GetDefaultPositions(), np.zeros(plant.num_velocities())]))
    for name, size in (("joystick_axes", 3), ("joystick_twist", 6), ("abort", 1), ("hand_state", 1)):
        fsm.GetInputPort(name).FixValue(context, np.zeros(size))
    Simulator(fsm, context).AdvanceTo(5.5 * StateMachineSettings().period)
    status = fsm.GetOutputPort("status").Eval(context)
    # Asked once at the start (within the mug's activation distance), refused, not asked again in place.
    assert planner.calls == 1 and status["mode"] == "DEFAULT" and status["reason"]["detail"] == "a test refusal"
    assert len(fsm.GetOutputPort("plans").Eval(context)) == 1


def test_default_gains_are_the_numbers_the_figures_were_measured_with():
    # The figures of docs/results.md were measured with these (800 N/m, 40 Nm/rad, 8 Nm/rad, 2 and 1 Nm s/rad;
    # 6 Nm/rad, 0.15 Nm s/rad on the fingers): derived from the EDAN-like arm, they stay within 0.5 %.
    from sct_drake.control.gains import finger_gains_for, impedance_gains_for

    control = make_control_plant(load_scenario("mug_table"))
    arm = impedance_gains_for(control, ImpedanceGains())
    derived = (arm.translational_stiffness, arm.rotational_stiffness, arm.null_space_stiffness, arm.null_space_damping, arm.joint_damping)
    np.testing.assert_allclose(derived, (800.0, 40.0, 8.0, 2.0, 1.0), rtol=5e-3)
    assert ImpedanceGains().damping_ratio == 0.9
    fingers = finger_gains_for(control, HandGains())
    np.testing.assert_allclose(fingers.stiffness, 6.0, rtol=5e-3)
    np.testing.assert_allclose(fingers.damping, 0.15, rtol=5e-3)
    assert HandGains().settle_time == 0.3
    assert math.isclose(Tolerances().path_deviation_rad, 0.3)
