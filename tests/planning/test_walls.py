"""The virtual walls outside a task (``sct_drake.planning.walls``): the guard alone on the mug
scene's planning model, the state machine with the guard and its inputs fixed, and closed-loop
runs with the stick held at full deflection toward the user."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from machine_harness import Machine
from pydrake.math import RigidTransform
from pydrake.multibody.tree import JacobianWrtVariable

from sct_drake.apps.simulation import run_simulation
from sct_drake.planning import PlanningSubsystem
from sct_drake.planning.walls import LEASH_M, WALL_MARGIN_M, WallGuard
from sct_drake.scene.joysticks import ExternalJoystick, RecordedJoystick
from sct_drake.scene.scenario import load_scenario, load_scenario_from_string
from sct_drake.scene.scenario import replace as replace_fields
from sct_drake.systems.shared_control import Mode, SharedControlStateMachine


@pytest.fixture(scope="module")
def planner():
    return PlanningSubsystem(load_scenario("mug_table"))


@pytest.fixture(scope="module")
def guard(planner):
    return WallGuard(planner.model)


def wall_distance(guard, scratch, q) -> float:
    """The nearest robot-to-wall distance at ``q`` (up to 0.2 m)."""
    far = WallGuard.__new__(WallGuard)
    far.__dict__.update(guard.__dict__, margin_m=0.2)
    distances = [d for (a, b), d in far._distances(scratch, q).items() if "virtual_walls" in guard._label[a] + guard._label[b]]
    return min(distances, default=0.2)


def near_wall(guard, distance: float) -> np.ndarray:
    """The mug scene's start with the mount joint turned toward the user until the nearest link is
    ``distance`` from the torso wall (bisection)."""
    plant, handles = guard.model.plant, guard.model.handles
    scratch = guard.new_scratch()
    q = plant.GetDefaultPositions().copy()
    mount = handles.arm_position_indices[0]
    low, high = q[mount], q[mount] + 1.5  # far from the wall, inside it
    assert wall_distance(guard, scratch, q) > distance
    for _ in range(40):
        q[mount] = (low + high) / 2
        low, high = (q[mount], high) if wall_distance(guard, scratch, q) > distance else (low, q[mount])
    return q


def ee_pose(guard, q) -> RigidTransform:
    context = guard.model.plant.CreateDefaultContext()
    guard.model.plant.SetPositions(context, q)
    return guard.model.handles.end_effector_frame.CalcPoseInWorld(context)


def toward_wall_twist(guard, q, speed: float) -> np.ndarray:
    """The EE's world twist (angular, linear) of turning the mount joint toward the user, with a
    linear speed of ``speed`` (m/s)."""
    plant, handles = guard.model.plant, guard.model.handles
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    J = plant.CalcJacobianSpatialVelocity(
        context, JacobianWrtVariable.kV, handles.end_effector_frame, np.zeros(3), plant.world_frame(), plant.world_frame()
    )
    twist = J[:, handles.arm_velocity_indices[0]]
    return twist * speed / np.linalg.norm(twist[3:])


def moved(X: RigidTransform, twist: np.ndarray, dt: float) -> RigidTransform:
    from sct_drake.systems.shared_control import integrate_twist

    return integrate_twist(X, twist, dt)


def test_guard_refuses_a_step_that_brings_the_arm_nearer_the_wall_within_the_margin(guard):
    q = near_wall(guard, WALL_MARGIN_M * 0.7)
    X = ee_pose(guard, q)
    verdict = guard.judge(guard.new_scratch(), q, None, X, X, moved(X, toward_wall_twist(guard, q, 0.05), 0.02), 0.02)
    assert not verdict.allowed and not verdict.leash
    assert "virtual_walls::" in verdict.pair[0] and verdict.pair[1].startswith("edan::")
    assert verdict.distance_m < WALL_MARGIN_M


def test_guard_allows_the_step_away_from_the_wall_from_within_the_margin(guard):
    q = near_wall(guard, WALL_MARGIN_M * 0.7)
    X = ee_pose(guard, q)
    assert guard.judge(guard.new_scratch(), q, None, X, X, moved(X, -toward_wall_twist(guard, q, 0.05), 0.02), 0.02).allowed


def test_guard_allows_a_step_toward_a_wall_that_stays_outside_the_margin(guard):
    q = near_wall(guard, WALL_MARGIN_M + 0.03)
    X = ee_pose(guard, q)
    assert guard.judge(guard.new_scratch(), q, None, X, X, moved(X, toward_wall_twist(guard, q, 0.05), 0.02), 0.02).allowed


def test_guard_looks_ahead_of_the_step(guard):
    """A step of 2 mm from 1 mm outside the margin is refused: carried on for the look-ahead it enters it."""
    q = near_wall(guard, WALL_MARGIN_M + 0.001)
    X = ee_pose(guard, q)
    twist = toward_wall_twist(guard, q, 0.1)
    assert not guard.judge(guard.new_scratch(), q, None, X, X, moved(X, twist, 0.02), 0.02).allowed
    no_lookahead = WallGuard(guard.model, lookahead_s=0.0)
    assert no_lookahead.judge(no_lookahead.new_scratch(), q, None, X, X, moved(X, twist, 0.02), 0.02).allowed


def test_guard_holds_a_command_that_would_run_ahead_of_the_arm_beyond_the_leash(guard):
    q = guard.model.plant.GetDefaultPositions()
    X = ee_pose(guard, q)
    X_far = RigidTransform(X.rotation(), X.translation() + [LEASH_M * 1.5, 0, 0])
    verdict = guard.judge(guard.new_scratch(), q, None, X, X_far, moved(X_far, np.array([0, 0, 0, 0.1, 0, 0]), 0.02), 0.02)
    assert verdict.leash and not verdict.allowed
    # Back toward the arm is allowed from there.
    assert guard.judge(guard.new_scratch(), q, None, X, X_far, moved(X_far, np.array([0, 0, 0, -0.1, 0, 0]), 0.02), 0.02).allowed


def test_guard_with_no_motion_allows_without_a_query(guard):
    q = near_wall(guard, 0.005)
    X = ee_pose(guard, q)
    assert guard.judge(None, q, None, X, X, X, 0.02).allowed  # no scratch needed: nothing moves


@settings(max_examples=25, deadline=None)
@given(direction=st.lists(st.floats(-1, 1), min_size=6, max_size=6).filter(lambda v: np.linalg.norm(v) > 0.1), speed=st.floats(0.2, 1.0))
def test_guard_allows_every_direction_far_from_the_walls(guard, direction, speed):
    """At the mug scene's start (7 cm from the walls) any twist up to the joystick's full speed passes."""
    q = guard.model.plant.GetDefaultPositions()
    X = ee_pose(guard, q)
    direction = np.array(direction) / np.linalg.norm(direction)
    twist = np.concatenate([direction[:3] * 0.3, direction[3:] * 0.1]) * speed * 0.5
    assert guard.judge(guard.new_scratch(), q, None, X, X, moved(X, twist, 0.02), 0.02).allowed


@settings(max_examples=15, deadline=None)
@given(fraction=st.floats(0.1, 0.9), speed=st.floats(0.01, 0.1))
def test_guard_refuses_toward_the_wall_at_any_speed_within_the_margin(guard, fraction, speed):
    q = near_wall(guard, WALL_MARGIN_M * fraction)
    X = ee_pose(guard, q)
    assert not guard.judge(guard.new_scratch(), q, None, X, X, moved(X, toward_wall_twist(guard, q, speed), 0.02), 0.02).allowed


def test_diagram_has_no_guard_with_the_virtual_walls_off():
    from sct_drake.station.diagram import MakeSharedControlDiagram

    path = load_scenario("mug_table").source
    scenario = load_scenario_from_string(open(path).read().replace("virtual_walls: true", "virtual_walls: false"), source=path)
    built = MakeSharedControlDiagram(replace_fields(scenario, joystick=ExternalJoystick()))
    context = built.diagram.CreateDefaultContext()
    assert built.state_machine.GetOutputPort("status").Eval(built.state_machine.GetMyContextFromRoot(context))["walls"] is None
    walled = MakeSharedControlDiagram(replace_fields(load_scenario("mug_table"), joystick=ExternalJoystick()))
    status = walled.state_machine.GetOutputPort("status").Eval(walled.state_machine.GetMyContextFromRoot(walled.diagram.CreateDefaultContext()))
    assert status["walls"] == {"held_s": 0.0, "count": 0, "holding": False, "pair": None, "distance_m": None, "posture": None}


# -- the state machine with the guard, inputs fixed --------------------------------------------
@pytest.fixture()
def guarded(planner, guard):
    def make(q):
        X = ee_pose(guard, q)
        fsm = SharedControlStateMachine(planner, planner.model.handles, initial_pose=X, activation="off", walls=guard)
        return Machine(planner, fsm, q=q)

    return make


def test_state_machine_holds_the_command_toward_the_wall_and_counts_the_hold(guarded, guard):
    q = near_wall(guard, WALL_MARGIN_M * 0.7)
    machine = guarded(q)
    machine.set_inputs(twist=toward_wall_twist(guard, q, 0.05))
    X_before = machine.state().X_command
    state = machine.step(5)
    assert state.mode is Mode.DEFAULT
    assert np.allclose(state.X_command.GetAsMatrix4(), X_before.GetAsMatrix4())
    assert state.walls.holding and state.walls.count == 1
    assert state.walls.held_s == pytest.approx(5 * machine.fsm.period)
    status = machine.fsm.GetOutputPort("status").Eval(machine.context)
    assert status["walls"]["holding"] and status["walls"]["pair"][0].startswith("virtual_walls::")


def test_state_machine_moves_the_command_away_from_the_wall(guarded, guard):
    q = near_wall(guard, WALL_MARGIN_M * 0.7)
    machine = guarded(q)
    machine.set_inputs(twist=-toward_wall_twist(guard, q, 0.05))
    X_before = machine.state().X_command
    state = machine.step(3)
    assert np.linalg.norm(state.X_command.translation() - X_before.translation()) == pytest.approx(3 * 0.05 * machine.fsm.period, rel=1e-6)
    assert not state.walls.holding and state.walls.count == 0


def test_state_machine_without_the_guard_lets_the_command_into_the_wall(planner, guard):
    q = near_wall(guard, WALL_MARGIN_M * 0.7)
    fsm = SharedControlStateMachine(planner, planner.model.handles, initial_pose=ee_pose(guard, q), activation="off")
    machine = Machine(planner, fsm, q=q)
    machine.set_inputs(twist=toward_wall_twist(guard, q, 0.05))
    X_before = machine.state().X_command
    assert not np.allclose(machine.step(5).X_command.translation(), X_before.translation())
    assert machine.fsm.GetOutputPort("status").Eval(machine.context)["walls"] is None


# -- closed loop: the stick held toward the user -----------------------------------------------
def far_scene():
    """The mug scene with the table and the mug 1.5 m farther: no task within reach."""
    path = load_scenario("mug_table").source
    text = (
        open(path)
        .read()
        .replace("xyz: [1.25, -0.45, 0.0]", "xyz: [2.75, -0.45, 0.0]")
        .replace("xyz: [1.05, -0.42, 0.72]", "xyz: [2.55, -0.42, 0.72]")
    )
    return load_scenario_from_string(text, source=path)


def held_stick(axes, *, rotate=False, abort_at=None, forward_until=0.0, duration=10.0):
    """A recording (times, axes, buttons): axis 0 forward until ``forward_until``, abort pressed
    at ``abort_at``, the mode switched to rotation if ``rotate``, then ``axes`` held for ``duration``."""
    times = np.arange(0.0, forward_until + 0.6 + duration, 0.05)
    axes_out, buttons = np.zeros((len(times), 3)), np.zeros((len(times), 2))
    start = forward_until + 0.5
    for i, t in enumerate(times):
        if t < forward_until:
            axes_out[i] = (1, 0, 0)
        if abort_at is not None and abort_at <= t < abort_at + 0.15:
            buttons[i, 1] = 1
        if rotate and start - 0.2 <= t < start - 0.1:
            buttons[i, 0] = 1
        if t >= start:
            axes_out[i] = axes
    return RecordedJoystick.of(times, axes_out, buttons)


@pytest.mark.slow
@pytest.mark.parametrize("axes, rotate", [((0, 1, 0), False), ((-1, 0, 0), True)], ids=["left_toward_the_user", "rotate_roll_back"])
def test_default_mode_at_full_deflection_toward_the_user_touches_no_wall(axes, rotate):
    report = run_simulation(replace_fields(far_scene(), joystick=held_stick(axes, rotate=rotate)))
    assert report.activated is False
    assert report.walls_contacts == {"checks": 0, "first": None}
    assert report.walls_held_s > 0 and report.walls_held >= 1


@pytest.mark.slow
def test_after_an_abort_mid_grasp_the_stick_toward_the_user_touches_no_wall():
    report = run_simulation(replace_fields(load_scenario("mug_table"), joystick=held_stick((0, 1, 0), abort_at=3.8, forward_until=3.8)))
    assert report.states[-2:] == ["close_hand", "aborted"]
    assert report.walls_contacts["checks"] == 0
    assert report.walls_held_s > 0


def test_guard_stops_an_arm_whose_own_motion_carries_it_into_the_wall(guard):
    """No new command, but the arm moving toward the wall (the elbow swinging in, say): stop."""
    q = near_wall(guard, WALL_MARGIN_M * 0.9)
    X = ee_pose(guard, q)
    v = np.zeros(guard.model.plant.num_velocities())
    v[guard.model.handles.arm_velocity_indices[0]] = 0.1  # the mount joint turning toward the user
    verdict = guard.judge(guard.new_scratch(), q, v, X, X, X, 0.02)
    assert verdict.stop and not verdict.allowed
    assert guard.judge(guard.new_scratch(), q, -v, X, X, X, 0.02).allowed  # turning away


def test_state_machine_stop_puts_the_command_at_the_measured_pose_once(guarded, guard):
    q = near_wall(guard, WALL_MARGIN_M * 0.9)
    machine = guarded(q)
    X_arm = ee_pose(guard, q)
    X_ahead = RigidTransform(X_arm.rotation(), X_arm.translation() + [0.02, 0, 0])
    machine.fsm.set_command(machine.context, X_ahead)
    v = np.zeros(machine.plant.num_velocities())
    v[machine.handles.arm_velocity_indices[0]] = 0.1
    machine.fsm.GetInputPort("plant_state").FixValue(machine.context, np.concatenate([q, v]))
    state = machine.step()
    assert state.walls.stopped and state.walls.holding
    assert np.allclose(state.X_command.translation(), X_arm.translation())
    # The arm moved on a little: the command stays where the stop began.
    q2 = q.copy()
    q2[machine.handles.arm_position_indices[0]] += 0.002
    machine.fsm.GetInputPort("plant_state").FixValue(machine.context, np.concatenate([q2, v]))
    assert np.allclose(machine.step().X_command.translation(), X_arm.translation())


def test_nullspace_posture_follows_the_walls_hold_then_returns_to_the_default():
    from pydrake.systems.analysis import Simulator

    from sct_drake.systems.guidance import NullspacePosture

    q_default, q_held = np.zeros(3), np.array([0.1, -0.2, 0.3])
    system = NullspacePosture(q_default, period=0.02)
    context = system.CreateDefaultContext()
    port = system.GetInputPort("status")
    simulator = Simulator(system, context)
    port.FixValue(context, {"walls": {"posture": list(q_held)}})
    simulator.AdvanceTo(0.03)
    assert np.allclose(system.GetOutputPort("nullspace_posture").Eval(context), q_held)
    port.FixValue(context, {"walls": {"posture": [np.nan, 0, 0]}})  # a bad posture is none
    simulator.AdvanceTo(0.05)
    assert np.allclose(system.GetOutputPort("nullspace_posture").Eval(context), q_default)


def test_the_base_column_keeps_only_a_contact_clearance_and_the_arm_the_full_margin(guard):
    """The bodies inboard of the shoulder (the mount lever beside a wheel) keep BASE_MARGIN_M;
    every body from the shoulder on keeps the full margin."""
    from sct_drake.planning.walls import BASE_MARGIN_M

    handles, inspector = guard.model.handles, guard.model.scene_graph.model_inspector()
    plant = guard.model.plant
    outboard = set(plant.GetBodiesKinematicallyAffectedBy([handles.shoulder_joint.index()]))
    margins = {}
    for geometry_id, margin in guard._geometry_margin.items():
        body = plant.GetBodyFromFrameId(inspector.GetFrameId(geometry_id)).index()
        margins.setdefault(body in outboard, set()).add(margin)
    assert margins[False] == {BASE_MARGIN_M} and margins[True] == {WALL_MARGIN_M}


@pytest.mark.slow
def test_the_demo_approach_to_the_mug_is_never_held_by_the_walls():
    """Backed off from the mug (the demo's start) the Automaton's approach passes the wheelchair's
    wheel with the mount lever a few millimetres from it: no stop, no hold."""
    from sct_drake.apps.demo import backed_off

    report = run_simulation(backed_off(load_scenario("mug_table")))
    assert report.success and report.walls_held == 0 and report.walls_contacts["checks"] == 0
