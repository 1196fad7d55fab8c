"""Simulated users: the goal-directed driver on fixed inputs (FixValue) (the impairments:
tests/systems/test_impairments.py)."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import Simulator

from sct_drake.control.hand import HAND_CLOSED, HAND_MOVING
from sct_drake.planning import PlanningSubsystem
from sct_drake.scene.scenario import load_scenario
from sct_drake.systems.automaton import APPROACH_GAIN
from sct_drake.systems.impairments import PERIOD_S
from sct_drake.systems.joystick import MODE_SWITCH_BUTTON, ROTATION, TRANSLATION
from sct_drake.systems.users import LOOK_S, MIN_DEFLECTION, PRESS_S, RETRY_BUDGET, GoalDirectedUser, UserMemory, UserModel


def test_an_unknown_level_is_refused():
    with pytest.raises(ValueError, match="unknown impairment"):
        UserModel.of("mild")


# -- GoalDirectedUser -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def planner():
    return PlanningSubsystem(load_scenario("mug_table"))


def _status(mode="DEFAULT", *, reason=None, completed=0):
    return {"mode": mode, "activations": 0, "completed": completed, "visited": [], "reason": reason}


def _user(planner, *, shared_control=True, status=None, control_mode=TRANSLATION, hand_state=HAND_MOVING, memory=None, q=None):
    plant = planner.model.plant
    user = GoalDirectedUser(planner, planner.model.handles, "mug", shared_control=shared_control)
    context = user.CreateDefaultContext()
    q = plant.GetDefaultPositions() if q is None else q
    user.GetInputPort("status").FixValue(context, status if status is not None else _status())
    user.GetInputPort("plant_state").FixValue(context, np.concatenate([q, np.zeros(plant.num_velocities())]))
    user.GetInputPort("control_mode").FixValue(context, [float(control_mode)])
    user.GetInputPort("hand_state").FixValue(context, [float(hand_state)])
    if memory is not None:
        context.SetAbstractState(0, memory)
    return user, context


def _eval(user, context):
    return tuple(user.GetOutputPort(name).Eval(context).copy() for name in ("axes", "buttons", "hand"))


def _ee(planner, q=None):
    context = planner.model.plant.CreateDefaultContext()
    if q is not None:
        planner.model.plant.SetPositions(context, q)
    return planner.model.handles.end_effector_frame.CalcPoseInWorld(context)


def _update(user, context, seconds=PERIOD_S):
    simulator = Simulator(user, context)
    simulator.AdvanceTo(context.get_time() + seconds)
    return user.memory(context)


def test_with_shared_control_in_default_mode_it_drives_as_the_automaton(planner):
    user, context = _user(planner)
    q = planner.model.plant.GetDefaultPositions()
    X = _ee(planner)
    task = planner.tasks_at(q)["mug"]
    entry = task.tsr.poses(task.tsr.closest(X))[0]
    axes, buttons, _ = _eval(user, context)
    np.testing.assert_allclose(axes, np.clip(APPROACH_GAIN * (entry.translation() - X.translation()), -1, 1), atol=1e-12)
    np.testing.assert_array_equal(buttons, [0.0, 0.0])


def test_with_shared_control_it_pushes_progress_when_active_slowing_near_the_target_and_lets_go_after_completion(planner):
    np.testing.assert_array_equal(_eval(*_user(planner, status=_status("ACTIVE")))[0], [1.0, 0.0, 0.0])
    X = _ee(planner)
    far = _status("ACTIVE") | {"target": RigidTransform(X.rotation(), X.translation() + [0.3, 0.0, 0.0])}
    near = _status("ACTIVE") | {"target": RigidTransform(X.rotation(), X.translation() + [0.005, 0.0, 0.0])}
    assert _eval(*_user(planner, status=far))[0][0] == 1.0
    assert _eval(*_user(planner, status=near))[0][0] == pytest.approx(MIN_DEFLECTION)
    np.testing.assert_array_equal(_eval(*_user(planner, status=_status(completed=1)))[0], np.zeros(3))


def test_after_a_refusal_it_moves_the_hand_to_retry_and_gives_up_after_its_budget(planner):
    refused = _status(reason={"kind": "collision", "failed_step": "A1"}) | {"checks": 1}
    user, context = _user(planner, status=refused)
    np.testing.assert_array_equal(_eval(user, context)[0], np.zeros(3))  # it has not looked yet
    memory = _update(user, context)
    assert memory.refusals == 1 and memory.retry_pose is None and not memory.gave_up
    memory = _update(user, context)
    assert memory.retry_pose is not None
    retry = RigidTransform(np.asarray(memory.retry_pose))
    assert np.linalg.norm(_eval(user, context)[0]) > 0  # on its way to the retry pose
    task = planner.tasks()["mug"]
    assert task.tsr.distance(retry) <= task.template.activation_distance  # it retries within reach of the check
    user, context = _user(planner, status=refused | {"checks": 2 + RETRY_BUDGET}, memory=memory)
    memory = _update(user, context)
    assert memory.gave_up
    np.testing.assert_array_equal(_eval(user, context)[0], np.zeros(3))


def test_with_a_suggestion_offered_it_presses_guide_and_pushes_while_guided(planner):
    refused = _status(reason={"kind": "collision", "failed_step": "A1"}) | {"checks": 1}
    offered = refused | {"guidance": {"phase": "offered", "task": "mug"}}
    user, context = _user(planner, status=offered)
    assert user.GetOutputPort("guide").Eval(context)[0] == 1.0
    np.testing.assert_array_equal(_eval(user, context)[0], np.zeros(3))
    _update(user, context)
    assert _update(user, context).guided and user.memory(context).retry_pose is None
    guiding = refused | {"guidance": {"phase": "guiding", "task": "mug"}}
    user, context = _user(planner, status=guiding)
    assert user.GetOutputPort("guide").Eval(context)[0] == 0.0
    np.testing.assert_array_equal(_eval(user, context)[0], [1.0, 0.0, 0.0])


def test_it_counts_the_mode_switches_it_sees_and_the_time_it_waits_for_one(planner):
    user, context = _user(planner, control_mode=TRANSLATION)
    _update(user, context, 5 * PERIOD_S)
    assert user.memory(context).mode_switches == 0 and user.memory(context).switching_s == 0.0
    user.GetInputPort("control_mode").FixValue(context, [float(ROTATION)])
    memory = _update(user, context, LOOK_S + 10 * PERIOD_S)
    assert memory.mode_switches == 1
    assert memory.switching_s == pytest.approx(LOOK_S + 10 * PERIOD_S, abs=1.5 * PERIOD_S)  # the look included
    assert memory.presses == 1


def test_in_the_wrong_control_mode_it_moves_no_axis_and_presses_the_mode_switch_once_per_look(planner):
    user, context = _user(planner, control_mode=ROTATION)
    assert np.all(_eval(user, context)[0] == 0.0)
    memory = _update(user, context)
    assert memory.wrong_since == pytest.approx(0.0) and memory.last_press == -np.inf  # it looks first
    memory = _update(user, context, LOOK_S)
    assert memory.last_press == pytest.approx(LOOK_S) and memory.presses == 1
    assert _eval(user, context)[1][MODE_SWITCH_BUTTON] == 1.0
    _update(user, context, PRESS_S + 0.05)  # still the wrong mode: it waits before pressing again
    assert user.memory(context).last_press == pytest.approx(LOOK_S)
    assert _eval(user, context)[1][MODE_SWITCH_BUTTON] == 0.0


def test_without_shared_control_it_translates_toward_the_entry_and_steps_on_at_a_via_pose(planner):
    user, context = _user(planner, shared_control=False)
    q = planner.model.plant.GetDefaultPositions()
    X = _ee(planner)
    task = planner.tasks_at(q)["mug"]
    error = task.tsr.poses(task.tsr.closest(X))[0].translation() - X.translation()
    axes, _, hand = _eval(user, context)
    assert float(axes @ error) > 0 and np.linalg.norm(axes) >= 0.25 - 1e-9
    assert hand[0] == 0.0
    poses = tuple(X.GetAsMatrix4() for _ in range(4))  # the EE at the via pose of state 1
    user, context = _user(planner, shared_control=False, memory=UserMemory(phase=1, poses=poses))
    np.testing.assert_array_equal(_eval(user, context)[0], np.zeros(3))
    memory = _update(user, context)
    assert memory.phase == 2 and all(np.array_equal(a, b) for a, b in zip(memory.poses, poses))


def test_without_shared_control_it_closes_the_hand_by_button_and_waits_for_the_fingers(planner):
    states = planner.tasks()["mug"].template.states
    close = next(i for i, s in enumerate(states) if s.until == "hand_closed")
    poses = tuple(np.eye(4) for _ in range(4))
    user, context = _user(planner, shared_control=False, memory=UserMemory(phase=close, poses=poses), hand_state=HAND_MOVING)
    axes, _, hand = _eval(user, context)
    np.testing.assert_array_equal(axes, np.zeros(3))
    assert hand[0] == 1.0
    assert _update(user, context).phase == close
    user, context = _user(planner, shared_control=False, memory=UserMemory(phase=close, poses=poses), hand_state=HAND_CLOSED)
    assert _update(user, context).phase == close + 1
    user, context = _user(planner, shared_control=False, memory=UserMemory(phase=len(states), poses=poses))
    axes, _, hand = _eval(user, context)
    np.testing.assert_array_equal(axes, np.zeros(3))
    assert hand[0] == 1.0  # the last state (lift) holds the hand closed


def test_without_shared_control_near_a_via_pose_with_the_wrong_orientation_it_wants_rotation(planner):
    X = _ee(planner)
    target = RigidTransform(X.rotation() @ RotationMatrix(RollPitchYaw(0.0, 0.0, 0.5)), X.translation() + [0.01, 0.0, 0.0])
    poses = tuple(target.GetAsMatrix4() for _ in range(4))
    user, context = _user(planner, shared_control=False, memory=UserMemory(phase=1, poses=poses), control_mode=ROTATION)
    axes, wanted, _, reached = user.intent(context, user.memory(context))
    assert wanted == ROTATION and not reached
    assert np.linalg.norm(axes) >= 0.25 - 1e-9
    np.testing.assert_array_equal(_eval(user, context)[0], axes)
