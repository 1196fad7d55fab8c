"""Automaton alone: a fixed ``status`` dict (as the state machine outputs it) and plant state."""

import numpy as np
import pytest
from pydrake.math import RigidTransform

from sct_drake.planning import PlanningSubsystem
from sct_drake.scene.scenario import load_scenario
from sct_drake.systems.automaton import APPROACH_GAIN, Automaton
from sct_drake.systems.joystick import NUM_BUTTONS


@pytest.fixture(scope="module")
def planner():
    return PlanningSubsystem(load_scenario("mug_table"))


@pytest.fixture(scope="module")
def automaton(planner):
    return Automaton(planner, planner.model.handles, "mug")


def _status(mode="DEFAULT", *, reason=None, completed=0):
    return {
        "mode": mode,
        "activations": 0,
        "completed": completed,
        "visited": [],
        "reason": reason,
        "sct_state": None,
        "task": None,
        "target": None,
        "progress": 0.0,
    }


def _outputs(planner, automaton, status, q=None):
    plant = planner.model.plant
    q = plant.GetDefaultPositions() if q is None else q
    context = automaton.CreateDefaultContext()
    automaton.GetInputPort("status").FixValue(context, status)
    automaton.GetInputPort("plant_state").FixValue(context, np.concatenate([q, np.zeros(plant.num_velocities())]))
    return automaton.GetOutputPort("axes").Eval(context).copy(), automaton.GetOutputPort("buttons").Eval(context).copy()


def _start_ee_pose(planner) -> RigidTransform:
    return planner.model.handles.end_effector_frame.CalcPoseInWorld(planner.model.plant.CreateDefaultContext())


def _mug_at(planner, position) -> np.ndarray:
    """The start configuration with the (free) mug moved to ``position``."""
    plant = planner.model.plant
    context = plant.CreateDefaultContext()
    body = plant.get_body(plant.GetBodyIndices(planner.model.handles.objects["mug"])[0])
    plant.SetFreeBodyPose(context, body, RigidTransform(np.asarray(position, dtype=float)))
    return plant.GetPositions(context)


def test_in_active_mode_it_pushes_the_progress_axis_forward(planner, automaton):
    axes, buttons = _outputs(planner, automaton, _status("ACTIVE"))
    np.testing.assert_array_equal(axes, [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(buttons, np.zeros(NUM_BUTTONS))


def test_in_default_mode_it_translates_toward_the_entry_of_its_task(planner, automaton):
    q = planner.model.plant.GetDefaultPositions()
    X = _start_ee_pose(planner)
    task = planner.tasks_at(q)["mug"]
    entry = task.tsr.poses(task.tsr.closest(X))[0]
    error = entry.translation() - X.translation()
    axes, buttons = _outputs(planner, automaton, _status("DEFAULT"), q)
    np.testing.assert_allclose(axes, np.clip(APPROACH_GAIN * error, -1.0, 1.0), atol=1e-12)
    assert float(axes @ error) > 0.0  # a step along the command gets closer to the entry
    assert np.linalg.norm(axes) > 0.1
    np.testing.assert_array_equal(buttons, np.zeros(NUM_BUTTONS))


def test_far_from_the_mug_the_approach_command_saturates_toward_it(planner, automaton):
    # The mug 0.6 m ahead in +x, its bottom 5 cm below the EE: the nearest entry (0.15 m before
    # the mug, 3.5 to 6.5 cm above its bottom) is straight ahead, within 1.5 cm in height.
    p_ee = _start_ee_pose(planner).translation()
    q = _mug_at(planner, p_ee + [0.6, 0.0, -0.05])
    axes, _ = _outputs(planner, automaton, _status("DEFAULT"), q)
    assert axes[0] == 1.0
    assert abs(axes[1]) < 0.05
    assert abs(axes[2]) <= APPROACH_GAIN * 0.015 + 1e-6
    # Behind the EE: full deflection backwards.
    q = _mug_at(planner, p_ee + [-0.6, 0.0, -0.05])
    axes, _ = _outputs(planner, automaton, _status("DEFAULT"), q)
    assert axes[0] == -1.0


def test_after_a_refusal_it_lets_go(planner, automaton):
    reason = {"kind": "collision", "task": "mug", "failed_step": "A1"}
    axes, buttons = _outputs(planner, automaton, _status("DEFAULT", reason=reason))
    np.testing.assert_array_equal(axes, np.zeros(3))
    np.testing.assert_array_equal(buttons, np.zeros(NUM_BUTTONS))


def test_after_completion_it_lets_go(planner, automaton):
    axes, buttons = _outputs(planner, automaton, _status("DEFAULT", completed=1))
    np.testing.assert_array_equal(axes, np.zeros(3))
    np.testing.assert_array_equal(buttons, np.zeros(NUM_BUTTONS))


def test_without_a_status_it_outputs_zeros(planner, automaton):
    axes, buttons = _outputs(planner, automaton, {})
    np.testing.assert_array_equal(axes, np.zeros(3))
    np.testing.assert_array_equal(buttons, np.zeros(NUM_BUTTONS))
