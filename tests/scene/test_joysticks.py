"""The scenario's joystick source (a tagged union) and its plant config: what YAML loads into, round
trips through Drake's YAML and pickle, the systems each source builds, and the errors naming the field."""

import pickle

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.systems.analysis import Simulator

from sct_drake.scene.joysticks import AutomatonJoystick, BrowserJoystick, ExternalJoystick, RecordedJoystick, SimulatedUserJoystick, joystick_task
from sct_drake.scene.scenario import Scenario, ScenarioError, load_scenario, load_scenario_from_string, replace, with_state_machine
from sct_drake.station.diagram import MakeSharedControlDiagram

MUG = load_scenario("mug_table").source


def _mug_with(extra: str):
    return load_scenario_from_string(open(MUG).read() + "\n" + extra + "\n", source=MUG)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("", AutomatonJoystick()),
        ("joystick: !AutomatonJoystick {task: mug}", AutomatonJoystick(task="mug")),
        ("joystick: {task: mug}", AutomatonJoystick(task="mug")),  # untagged: the first member
        ("joystick: !BrowserJoystick {gamepad: false}", BrowserJoystick(gamepad=False)),
        ("joystick: !SimulatedUserJoystick {impairment: severe, seed: 4}", SimulatedUserJoystick(impairment="severe", seed=4)),
        ("joystick: !ExternalJoystick {}", ExternalJoystick()),
        ("joystick: !RecordedJoystick {times: [0, 1], axes: [[1, 0, 0], [0, 0, 0]]}", RecordedJoystick(times=[0, 1], axes=[[1, 0, 0], [0, 0, 0]])),
    ],
)
def test_each_tag_loads_into_its_joystick_source(text, expected):
    assert _mug_with(text).joystick == expected


def test_a_scenario_round_trips_through_drakes_yaml_and_pickle_with_its_plant_config_and_joystick():
    scenario = _mug_with("joystick: !SimulatedUserJoystick {impairment: moderate, seed: 2, task: mug}")
    scenario = replace(scenario, plant_config=type(scenario.plant_config)(time_step=0.003, contact_model="hydroelastic_with_fallback"))
    loaded = yaml_load_typed(schema=Scenario, data=yaml_dump_typed(scenario))
    assert loaded.joystick == scenario.joystick
    assert repr(loaded.plant_config) == repr(scenario.plant_config)
    unpickled = pickle.loads(pickle.dumps(scenario))
    assert repr(unpickled.plant_config) == repr(scenario.plant_config) and unpickled.joystick == scenario.joystick


def test_the_plant_config_reaches_the_simulation_plant_and_keeps_the_defaults_it_does_not_set():
    default = load_scenario("mug_table")
    assert default.plant_config.time_step == 0.004 and default.plant_config.discrete_contact_approximation == "lagged"
    built = MakeSharedControlDiagram(replace(default, joystick=ExternalJoystick()))
    assert built.handles.plant.time_step() == 0.004
    assert built.handles.plant.get_discrete_contact_approximation().name == "kLagged"


@given(st.lists(st.floats(0.0, 100.0, allow_nan=False), min_size=1, max_size=12, unique=True), st.data())
def test_inline_samples_round_trip_through_yaml(times, data):
    times = sorted(times)
    axes = [data.draw(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3)) for _ in times]
    buttons = [data.draw(st.lists(st.sampled_from([0.0, 1.0]), min_size=2, max_size=2)) for _ in times]
    source = RecordedJoystick.of(np.array(times), np.array(axes), np.array(buttons), task="mug")
    back = yaml_load_typed(schema=RecordedJoystick, data=yaml_dump_typed(source))
    assert back == source and joystick_task(back) == "mug"


def test_a_recording_file_beside_the_scenario_drives_the_scripted_source_to_its_last_sample(tmp_path):
    (tmp_path / "push.csv").write_text("t,axis0,axis1,axis2,mode,abort\n0.0,1,0,0,0,0\n0.5,0,0,0,0,0\n")
    text = open(MUG).read() + "\njoystick: !RecordedJoystick {file: push.csv}\n"
    (tmp_path / "scene.yaml").write_text(text)
    scenario = load_scenario_from_string(text, source=str(tmp_path / "scene.yaml"))
    built = MakeSharedControlDiagram(scenario)
    assert built.joystick_end_s == 0.5 and built.source.get_name() == "scripted_joystick"
    simulator = Simulator(built.diagram)
    built.initialize(simulator.get_mutable_context())
    simulator.AdvanceTo(0.1)
    source_context = built.source.GetMyContextFromRoot(simulator.get_context())
    assert list(built.source.GetOutputPort("axes").Eval(source_context)) == [1.0, 0.0, 0.0]


def test_each_source_builds_its_systems_and_an_external_one_exports_the_joystick_inputs():
    scenario = load_scenario("mug_table")
    assert MakeSharedControlDiagram(scenario).source.get_name() == "automaton"
    user = MakeSharedControlDiagram(replace(scenario, joystick=SimulatedUserJoystick(impairment="moderate", seed=1)))
    assert user.diagram.HasSubsystemNamed("impaired_input")
    external = MakeSharedControlDiagram(replace(scenario, joystick=ExternalJoystick())).diagram
    assert all(external.HasInputPort(name) for name in ("joystick_axes", "joystick_buttons", "joystick_guide"))


def test_a_browser_source_reads_the_page_it_is_given_and_mixes_only_when_both_devices_are_on():
    from pydrake.geometry import Meshcat, MeshcatParams

    meshcat = Meshcat(MeshcatParams(host="127.0.0.1", port=0))
    scenario = load_scenario("mug_table")
    both = MakeSharedControlDiagram(replace(scenario, joystick=BrowserJoystick(key_labels={"KeyW": "forward"})), meshcat)
    assert both.source.get_name() == "joystick_mixer" and both.diagram.HasSubsystemNamed("keyboard_joystick")
    keys = MakeSharedControlDiagram(replace(scenario, joystick=BrowserJoystick(gamepad=False)), meshcat)
    assert keys.source.get_name() == "keyboard_joystick" and not keys.diagram.HasSubsystemNamed("gamepad_joystick")
    with pytest.raises(ValueError, match="needs a Meshcat page"):
        MakeSharedControlDiagram(replace(scenario, joystick=BrowserJoystick()))


@pytest.mark.parametrize(
    ("source", "message"),
    [
        (AutomatonJoystick(task="teapot"), r"field 'joystick.task': no task 'teapot' in the scenario \(tasks: mug\)"),
        (SimulatedUserJoystick(impairment="tired"), r"field 'joystick.impairment': unknown impairment 'tired'"),
    ],
)
def test_a_source_naming_what_the_scenario_lacks_is_refused_naming_the_field(source, message):
    with pytest.raises(ScenarioError, match=message):
        MakeSharedControlDiagram(replace(load_scenario("mug_table"), joystick=source))


def test_a_joystick_task_the_scenario_lacks_is_refused_when_the_scenario_loads():
    with pytest.raises(ScenarioError, match=r"mug_table.yaml: field 'joystick.task': no task 'teapot' in the scenario \(tasks: mug\)$"):
        _mug_with("joystick: !AutomatonJoystick {task: teapot}")


def test_the_state_machine_settings_of_a_scenario_change_with_with_state_machine_and_keep_its_source():
    scenario = load_scenario("mug_table")
    changed = with_state_machine(scenario, recheck=False, guidance=True, refinement="synchronous")
    machine = changed.control.state_machine
    assert (machine.recheck, machine.guidance, machine.refinement) == (False, True, "synchronous")
    assert scenario.control.state_machine.recheck and not scenario.control.state_machine.guidance
    assert changed.source == scenario.source
