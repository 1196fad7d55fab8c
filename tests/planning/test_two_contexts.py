"""All run-time state lives in the Context: two contexts of ONE shared-control diagram, simulated
interleaved with different joystick inputs, give exactly what two separate diagrams give (the
planner, the state machine's SCTs and plans, the controllers' scratch contexts are not shared
state)."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from sct_drake.apps.demo import backed_off
from sct_drake.scene.joysticks import ExternalJoystick
from sct_drake.scene.scenario import load_scenario
from sct_drake.scene.scenario import replace as replace_fields
from sct_drake.station.diagram import MakeSharedControlDiagram

DURATION_S = 4.0
STEP_S = 0.1


def _toward_the_mug(built) -> np.ndarray:
    """Full deflection along the straight line from the start EE to the mug's nearest entry."""
    planner = built.planner
    X = built.handles.end_effector_frame.CalcPoseInWorld(built.handles.plant.CreateDefaultContext())
    task = planner.tasks()["mug"]
    entry = task.tsr.poses(task.tsr.closest(X))[0]
    direction = entry.translation() - X.translation()
    return direction / np.abs(direction).max()


def _start(built, axes):
    context = built.diagram.CreateDefaultContext()
    built.diagram.GetInputPort("joystick_axes").FixValue(context, np.asarray(axes, dtype=float))
    built.diagram.GetInputPort("joystick_buttons").FixValue(context, np.zeros(2))
    built.initialize(context)
    simulator = Simulator(built.diagram, context)
    simulator.Initialize()
    return simulator


def _snapshot(built, simulator) -> dict:
    context = simulator.get_context()
    state = built.state_machine.machine_state(built.state_machine.GetMyContextFromRoot(context))
    plans = [{k: v for k, v in plan.to_json().items() if k != "timing_s"} for plan in state.plans]
    return {
        "plant_state": built.diagram.GetOutputPort("plant_state").Eval(context).copy(),
        "mode": state.mode.name,
        "visited": state.visited,
        "command": state.X_command.GetAsMatrix4(),
        "plans": plans,
        "sct_entry": None if state.sct is None else np.array(state.sct.b_entry),
    }


def _assert_same(a: dict, b: dict) -> None:
    np.testing.assert_array_equal(a["plant_state"], b["plant_state"])
    np.testing.assert_array_equal(a["command"], b["command"])
    assert (a["mode"], a["visited"]) == (b["mode"], b["visited"])
    assert repr(a["plans"]) == repr(b["plans"])
    if a["sct_entry"] is None:
        assert b["sct_entry"] is None
    else:
        np.testing.assert_array_equal(a["sct_entry"], b["sct_entry"])


@pytest.mark.slow
def test_two_contexts_of_one_diagram_interleaved_match_two_separate_diagrams():
    scenario = backed_off(load_scenario("mug_table"))  # out of activation distance at the start
    shared = MakeSharedControlDiagram(replace_fields(scenario, joystick=ExternalJoystick()))
    toward = _toward_the_mug(shared)
    inputs = {"approach": toward, "away": -toward * np.array([1.0, 1.0, 0.0])}
    interleaved = {name: _start(shared, axes) for name, axes in inputs.items()}
    for k in range(1, round(DURATION_S / STEP_S) + 1):
        for simulator in interleaved.values():  # A, B, A, B, ...
            simulator.AdvanceTo(k * STEP_S)
    together = {name: _snapshot(shared, simulator) for name, simulator in interleaved.items()}
    # The inputs made a difference: one run activated the mug's SCT, the other did not.
    assert together["approach"]["plans"] and together["approach"]["mode"] == "ACTIVE"
    assert not together["away"]["plans"] and together["away"]["mode"] == "DEFAULT"
    for name, axes in inputs.items():
        alone = MakeSharedControlDiagram(replace_fields(scenario, joystick=ExternalJoystick()))
        simulator = _start(alone, axes)
        simulator.AdvanceTo(DURATION_S)
        _assert_same(together[name], _snapshot(alone, simulator))
