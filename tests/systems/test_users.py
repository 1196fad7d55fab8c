"""Simulated users: the impairments' statistics against their parameters, the goal-directed driver
on fixed inputs (FixValue), determinism for a seed."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import Simulator

from sct_drake.control.hand import HAND_CLOSED, HAND_MOVING
from sct_drake.planning import PlanningSubsystem
from sct_drake.scene.scenario import load_scenario
from sct_drake.systems.automaton import APPROACH_GAIN
from sct_drake.systems.impairments import LEVELS, MODERATE, NONE, PERIOD_S, SEVERE, ImpairedInput, Impairment, delay_steps
from sct_drake.systems.joystick import ABORT_BUTTON, MODE_SWITCH_BUTTON, ROTATION, TRANSLATION
from sct_drake.systems.users import PRESS_S, GoalDirectedUser, UserMemory, UserModel

# -- ImpairedInput ----------------------------------------------------------------------------


def _drive(impairment, seed, intents, hand=0.0):
    """The outputs (axes, buttons, hand) of an ImpairedInput after each step of ``intents`` (n x 3
    axes, or (axes, buttons) pairs), one update per PERIOD_S."""
    system = ImpairedInput(impairment, seed)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    system.GetInputPort("intended_hand").FixValue(context, [hand])
    axes_out, buttons_out = [], []
    for k, intent in enumerate(intents):
        axes, buttons = intent if isinstance(intent, tuple) else (intent, np.zeros(2))
        system.GetInputPort("intended_axes").FixValue(context, np.asarray(axes, dtype=float))
        system.GetInputPort("intended_buttons").FixValue(context, np.asarray(buttons, dtype=float))
        simulator.AdvanceTo((k + 1) * PERIOD_S)  # the update at t = k dt has run (Drake runs it as the next step begins)
        axes_out.append(system.GetOutputPort("axes").Eval(context).copy())
        buttons_out.append(system.GetOutputPort("buttons").Eval(context).copy())
    return np.array(axes_out), np.array(buttons_out), system, context


def _constant(impairment, seed, seconds, axes=(0.0, 0.0, 0.0)):
    return _drive(impairment, seed, [np.asarray(axes, dtype=float)] * int(round(seconds / PERIOD_S)))


def test_without_impairment_the_output_is_the_intent():
    axes, buttons, system, context = _drive(NONE, 0, [(np.array([0.3, -0.5, 1.0]), np.array([1.0, 0.0]))] * 3)
    np.testing.assert_allclose(axes[-1], [0.3, -0.5, 1.0])
    np.testing.assert_array_equal(buttons[-1], [1.0, 0.0])


def test_the_hand_button_passes_and_effort_is_the_integral_of_the_absolute_axes():
    _, _, system, context = _constant(NONE, 0, 1.0, axes=(0.5, -0.25, 0.0))
    assert system.GetOutputPort("hand").Eval(context)[0] == 0.0
    assert system.GetOutputPort("effort").Eval(context)[0] == pytest.approx(0.75 * 1.0, abs=1e-9)


def test_a_nonfinite_intent_is_no_command():
    axes, buttons, _, _ = _drive(SEVERE, 1, [(np.array([np.nan, np.inf, -np.inf]), np.array([np.nan, 2.0]))] * 50)
    assert np.all(np.isfinite(axes)) and np.all(np.isfinite(buttons))
    quiet = Impairment(dead_band=0.0)
    axes, buttons, _, _ = _drive(quiet, 1, [(np.array([np.nan, 0.2, np.inf]), np.array([np.nan, 0.0]))] * 2)
    np.testing.assert_allclose(axes[-1], [0.0, 0.2, 0.0])
    np.testing.assert_array_equal(buttons[-1], [0.0, 0.0])


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    axes=st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=3, max_size=3),
    buttons=st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=2, max_size=2),
    level=st.sampled_from(sorted(LEVELS)),
    seed=st.integers(0, 2**31),
)
def test_outputs_are_finite_within_the_joystick_range_and_buttons_are_binary(axes, buttons, level, seed):
    out_axes, out_buttons, _, _ = _drive(LEVELS[level], seed, [(np.array(axes), np.array(buttons))] * 20)
    assert np.all(np.isfinite(out_axes)) and np.all(np.abs(out_axes) <= 1.0)
    assert set(np.unique(out_buttons)) <= {0.0, 1.0}


def test_the_dead_band_of_intent_drops_small_deflections_and_passes_larger_ones_unchanged():
    band = Impairment(dead_band=0.2)
    axes, _, _, _ = _drive(band, 0, [np.array([0.19, -0.19, 0.21])] * 2)
    np.testing.assert_allclose(axes[-1], [0.0, 0.0, 0.21])


def test_tremor_rms_matches_its_amplitude_and_its_spectrum_peaks_in_the_band():
    tremor = Impairment(tremor_rms=0.1, tremor_hz=6.0, tremor_bandwidth_hz=2.0)
    axes, _, _, _ = _constant(tremor, 3, 60.0)
    axes = axes[200:]  # past the filter's start from rest
    rms = np.sqrt(np.mean(axes**2, axis=0))
    np.testing.assert_allclose(rms, 0.1, rtol=0.12)
    segment = 512  # averaged periodogram (Welch, no overlap, Hann window)
    window = np.hanning(segment)
    spectra = [np.abs(np.fft.rfft(window * axes[i : i + segment, axis])) ** 2 for axis in range(3) for i in range(0, len(axes) - segment, segment)]
    frequencies = np.fft.rfftfreq(segment, PERIOD_S)
    peak = frequencies[int(np.argmax(np.mean(spectra, axis=0)))]
    assert 4.0 <= peak <= 12.0
    assert abs(peak - 6.0) < 0.6


def test_drift_has_its_standard_deviation_and_time_constant():
    drift = Impairment(drift_std=0.2, drift_tau_s=0.5)
    axes, _, _, _ = _constant(drift, 5, 150.0)
    np.testing.assert_allclose(np.std(axes, axis=0), 0.2, rtol=0.2)
    lag = int(round(0.5 / PERIOD_S))
    correlation = np.mean([np.corrcoef(axes[:-lag, i], axes[lag:, i])[0, 1] for i in range(3)])
    assert correlation == pytest.approx(math.exp(-1.0), abs=0.1)


def _onsets(pressed: np.ndarray) -> int:
    pressed = pressed > 0.5
    return int(np.sum(pressed[1:] & ~pressed[:-1]) + pressed[0])


@pytest.mark.slow
def test_unintended_presses_come_at_their_poisson_rates():
    presses = Impairment(mode_press_per_min=30.0, abort_press_per_min=12.0, press_s=0.1)
    seconds = 240.0
    _, buttons, _, _ = _constant(presses, 7, seconds)
    for button, rate in ((MODE_SWITCH_BUTTON, 30.0), (ABORT_BUTTON, 12.0)):
        count = _onsets(buttons[:, button])
        # Onsets can start only while the button is up: the expected count over the free time.
        free_s = seconds - np.sum(buttons[:, button] > 0.5) * PERIOD_S
        expected = rate / 60.0 * free_s
        assert abs(count - expected) <= 3.0 * math.sqrt(expected), (button, count, expected)
    held = np.diff(np.flatnonzero(np.diff(buttons[:, MODE_SWITCH_BUTTON]) != 0))[::2]
    assert np.all(held == int(round(0.1 / PERIOD_S)))


@pytest.mark.slow
def test_moments_of_no_input_come_at_their_rate_with_their_mean_duration():
    pauses = Impairment(pause_per_min=6.0, pause_s=1.0)
    seconds = 400.0
    axes, _, _, _ = _constant(pauses, 11, seconds, axes=(0.5, 0.5, 0.5))
    quiet = (axes[:, 0] == 0.0).astype(float)
    count = _onsets(quiet)
    expected = 6.0 / 60.0 * (seconds - np.sum(quiet) * PERIOD_S)
    assert abs(count - expected) <= 3.0 * math.sqrt(expected)
    mean = np.sum(quiet) * PERIOD_S / count
    assert mean == pytest.approx(1.0, abs=3.0 / math.sqrt(count))


@pytest.mark.parametrize("delay_s", [0.3, 0.6])
def test_the_reaction_delay_is_measured_by_cross_correlation(delay_s):
    rng = np.random.default_rng(0)
    steps = []
    while len(steps) < 1500:  # random steps, each held 0.1-0.5 s
        steps += [rng.uniform(-1, 1, 3)] * int(rng.integers(10, 50))
    intent = np.array(steps[:1500])
    axes, _, _, _ = _drive(Impairment(delay_s=delay_s), 0, list(intent))
    lags = np.arange(0, 100)
    score = [np.sum(intent[: len(intent) - lag, 0] * axes[lag:, 0]) / (len(intent) - lag) for lag in lags]
    assert lags[int(np.argmax(score))] * PERIOD_S == pytest.approx(delay_s, abs=PERIOD_S + 1e-9)
    assert delay_steps(Impairment(delay_s=delay_s)) + 1 == round(delay_s / PERIOD_S)


def test_a_seed_gives_the_same_command_and_another_seed_another():
    a, _, _, _ = _constant(SEVERE, 42, 3.0, axes=(0.3, 0.0, -0.3))
    b, _, _, _ = _constant(SEVERE, 42, 3.0, axes=(0.3, 0.0, -0.3))
    c, _, _, _ = _constant(SEVERE, 43, 3.0, axes=(0.3, 0.0, -0.3))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_the_levels_grow_from_none_to_severe_and_bad_parameters_are_refused():
    assert list(LEVELS) == ["none", "moderate", "severe"]
    for key in ("tremor_rms", "drift_std", "delay_s", "dead_band", "mode_press_per_min", "abort_press_per_min", "pause_per_min"):
        assert getattr(NONE, key) == 0.0 < getattr(MODERATE, key) < getattr(SEVERE, key)
    assert 4.0 <= SEVERE.tremor_hz <= MODERATE.tremor_hz <= 12.0
    for bad in ({"tremor_rms": -0.1}, {"delay_s": math.nan}, {"dead_band": 1.0}, {"tremor_hz": 80.0}):
        with pytest.raises(ValueError):
            Impairment(**bad)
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


def test_with_shared_control_it_pushes_progress_when_active_and_lets_go_after_a_refusal_or_completion(planner):
    np.testing.assert_array_equal(_eval(*_user(planner, status=_status("ACTIVE")))[0], [1.0, 0.0, 0.0])
    refused = _status(reason={"kind": "collision", "failed_step": "A1"})
    np.testing.assert_array_equal(_eval(*_user(planner, status=refused))[0], np.zeros(3))
    np.testing.assert_array_equal(_eval(*_user(planner, status=_status(completed=1)))[0], np.zeros(3))


def test_in_the_wrong_control_mode_it_moves_no_axis_and_presses_the_mode_switch_once_per_look(planner):
    user, context = _user(planner, control_mode=ROTATION)
    assert np.all(_eval(user, context)[0] == 0.0)
    memory = _update(user, context)
    assert memory.last_press == pytest.approx(0.0)
    assert _eval(user, context)[1][MODE_SWITCH_BUTTON] == 1.0
    _update(user, context, PRESS_S + 0.05)  # still the wrong mode: it waits before pressing again
    assert user.memory(context).last_press == pytest.approx(0.0)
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
