"""The Joystick system and its three sources (scripted, Meshcat keyboard, Meshcat gamepad), each
alone: CreateDefaultContext, FixValue on the inputs, Eval the outputs.

The Meshcat sources are driven through ``Meshcat._InjectWebsocketMessage``, Drake's testing hook
that feeds the server the msgpack message a browser would send (``{"type": "button", "name": ...}``
for a key press, ``{"type": "gamepad", "gamepad": {...}}`` for the Gamepad API).
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from meshcat_input import ConnectedPage, press_key, set_gamepad
from pydrake.geometry import Meshcat, MeshcatParams
from pydrake.systems.analysis import Simulator

from sct_drake.geometry.interpolation import DEFAULT_MAX_ANGULAR_SPEED, DEFAULT_MAX_LINEAR_SPEED
from sct_drake.systems.joystick import (
    ABORT_BUTTON,
    DEAD_ZONE,
    MODE_SWITCH_BUTTON,
    NUM_BUTTONS,
    PERIOD,
    ROTATION,
    TRANSLATION,
    Joystick,
    apply_dead_zone,
)
from sct_drake.systems.joystick_sources import (
    ABORT_KEY,
    DEFAULT_KEYS,
    MODE_SWITCH_KEY,
    JoystickMixer,
    MeshcatGamepadJoystickSource,
    MeshcatKeyboardJoystickSource,
    ScriptedJoystickSource,
)


# -- helpers ------------------------------------------------------------------------------------
def _press(meshcat: Meshcat, key: str) -> None:
    press_key(meshcat, key)


def _set_gamepad(meshcat: Meshcat, axes, buttons) -> None:
    set_gamepad(meshcat, axes, buttons)


def _joystick_context(joystick: Joystick, axes, buttons=(0.0, 0.0)):
    context = joystick.CreateDefaultContext()
    joystick.GetInputPort("axes").FixValue(context, np.asarray(axes, dtype=float))
    joystick.GetInputPort("buttons").FixValue(context, np.asarray(buttons, dtype=float))
    return context


def _periodic_update(joystick: Joystick, context) -> None:
    """Runs the joystick's periodic discrete update once and stores the result in ``context``."""
    values = joystick.EvalUniquePeriodicDiscreteUpdate(context)
    for group in range(values.num_groups()):
        context.SetDiscreteState(group, values.get_vector(group).CopyToVector())


def _mode(joystick: Joystick, context) -> float:
    return joystick.GetOutputPort("control_mode").Eval(context)[0]


@pytest.fixture(scope="module")
def meshcat():
    return Meshcat(MeshcatParams(port=0))


# -- dead zone ----------------------------------------------------------------------------------
def test_axes_inside_the_dead_zone_read_zero():
    np.testing.assert_array_equal(apply_dead_zone([0.0, 0.05, -DEAD_ZONE]), [0.0, 0.0, 0.0])
    joystick = Joystick()
    context = _joystick_context(joystick, [0.09, -0.09, 0.02])
    np.testing.assert_array_equal(joystick.GetOutputPort("axes").Eval(context), np.zeros(3))
    np.testing.assert_array_equal(joystick.GetOutputPort("twist").Eval(context), np.zeros(6))


def test_full_deflection_reads_one_and_a_sample_beyond_it_is_no_command():
    joystick = Joystick()
    context = _joystick_context(joystick, [1.0, -1.0, 1.0 + 1e-9])  # round-off is clipped
    np.testing.assert_allclose(joystick.GetOutputPort("axes").Eval(context), [1.0, -1.0, 1.0], atol=1e-12)
    context = _joystick_context(joystick, [1.0, -1.0, 2.5])  # a device out of range: the whole sample
    np.testing.assert_array_equal(joystick.GetOutputPort("axes").Eval(context), np.zeros(3))


def test_deflection_between_dead_zone_and_full_is_rescaled_linearly():
    joystick = Joystick(dead_zone=0.2)
    context = _joystick_context(joystick, [0.6, -0.4, 0.2])
    # (|a| - 0.2) / 0.8 with the sign of a.
    np.testing.assert_allclose(joystick.GetOutputPort("axes").Eval(context), [0.5, -0.25, 0.0], atol=1e-12)


# -- twist ----------------------------------------------------------------------------------------
def test_translation_mode_commands_a_linear_twist_scaled_to_the_max_linear_speed():
    joystick = Joystick(max_linear_speed=0.2, max_angular_speed=0.7)
    context = _joystick_context(joystick, [1.0, -0.55, 0.0])
    assert _mode(joystick, context) == TRANSLATION
    expected_axes = [1.0, -(0.55 - DEAD_ZONE) / (1.0 - DEAD_ZONE), 0.0]
    np.testing.assert_allclose(joystick.GetOutputPort("twist").Eval(context), [0, 0, 0] + [0.2 * a for a in expected_axes], atol=1e-12)


def test_rotation_mode_commands_an_angular_twist_scaled_to_the_max_angular_speed():
    joystick = Joystick(max_linear_speed=0.2, max_angular_speed=0.7)
    context = _joystick_context(joystick, [0.0, 1.0, -1.0], buttons=[1.0, 0.0])
    _periodic_update(joystick, context)
    assert _mode(joystick, context) == ROTATION
    np.testing.assert_allclose(joystick.GetOutputPort("twist").Eval(context), [0.0, 0.7, -0.7, 0.0, 0.0, 0.0], atol=1e-12)


def test_default_speeds_are_the_interpolator_limits():
    joystick = Joystick()
    context = _joystick_context(joystick, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(joystick.GetOutputPort("twist").Eval(context)[3:], [DEFAULT_MAX_LINEAR_SPEED, 0, 0])
    assert joystick.max_angular_speed == DEFAULT_MAX_ANGULAR_SPEED


# -- mode switch and abort -----------------------------------------------------------------------
def test_mode_toggles_once_per_rising_edge_of_the_mode_button():
    joystick = Joystick()
    context = _joystick_context(joystick, np.zeros(3))
    buttons = joystick.GetInputPort("buttons")
    modes = []
    for pressed in [0, 1, 1, 1, 0, 0, 1, 0, 1, 1]:
        buttons.FixValue(context, np.array([float(pressed), 0.0]))
        _periodic_update(joystick, context)
        modes.append(_mode(joystick, context))
    T, R = TRANSLATION, ROTATION
    assert modes == [T, R, R, R, R, R, T, T, R, R]


def test_a_held_mode_button_at_start_toggles_once_in_a_simulation():
    joystick = Joystick()
    context = _joystick_context(joystick, np.zeros(3), buttons=[1.0, 0.0])
    simulator = Simulator(joystick, context)
    simulator.AdvanceTo(19.5 * PERIOD)  # 20 periodic updates, the button held throughout
    assert _mode(joystick, context) == ROTATION  # one toggle (a level trigger would give 20)


def test_abort_output_follows_the_abort_button():
    joystick = Joystick()
    for pressed, expected in [(0.0, 0.0), (0.4, 0.0), (0.5, 1.0), (1.0, 1.0)]:
        buttons = np.zeros(NUM_BUTTONS)
        buttons[ABORT_BUTTON] = pressed
        context = _joystick_context(joystick, np.zeros(3), buttons=buttons)
        assert joystick.GetOutputPort("abort").Eval(context)[0] == expected
    # The abort button does not switch the mode.
    context = _joystick_context(joystick, np.zeros(3), buttons=[0.0, 1.0])
    _periodic_update(joystick, context)
    assert _mode(joystick, context) == TRANSLATION
    assert MODE_SWITCH_BUTTON != ABORT_BUTTON


# -- scripted source --------------------------------------------------------------------------------
def _scripted_outputs(source: ScriptedJoystickSource, t: float):
    context = source.CreateDefaultContext()
    context.SetTime(t)
    return source.GetOutputPort("axes").Eval(context).copy(), source.GetOutputPort("buttons").Eval(context).copy()


def test_scripted_source_holds_each_sample_until_the_next():
    source = ScriptedJoystickSource([0.5, 1.0, 1.2], [[1, 0, 0], [0, -0.5, 0], [0, 0, 0.25]], [[0, 0], [1, 0], [0, 1]], hold_time=0.6)
    for t, axes, buttons in [
        (0.5, [1, 0, 0], [0, 0]),
        (0.99, [1, 0, 0], [0, 0]),
        (1.0, [0, -0.5, 0], [1, 0]),
        (1.19, [0, -0.5, 0], [1, 0]),
        (1.2, [0, 0, 0.25], [0, 1]),
        (1.79, [0, 0, 0.25], [0, 1]),
    ]:
        got_axes, got_buttons = _scripted_outputs(source, t)
        np.testing.assert_array_equal(got_axes, axes, err_msg=f"t={t}")
        np.testing.assert_array_equal(got_buttons, buttons, err_msg=f"t={t}")


def test_a_script_gives_zero_before_its_first_sample_and_after_the_last_plus_hold_time():
    source = ScriptedJoystickSource([0.5, 1.0], [[1, 1, 1], [-1, -1, -1]], [[1, 1], [1, 1]], hold_time=0.1)
    for t in (0.0, 0.49, 1.11, 5.0):
        axes, buttons = _scripted_outputs(source, t)
        np.testing.assert_array_equal(axes, np.zeros(3), err_msg=f"t={t}")
        np.testing.assert_array_equal(buttons, np.zeros(NUM_BUTTONS), err_msg=f"t={t}")
    axes, _ = _scripted_outputs(source, 1.09)
    np.testing.assert_array_equal(axes, [-1, -1, -1])


def test_a_script_goes_silent_between_samples_further_apart_than_hold_time():
    # A recording with a gap: the last sample is not repeated through the user's silence.
    source = ScriptedJoystickSource([0.0, 0.1, 2.1], [[1, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1], [0, 1], [0, 0]])
    for t, axes, buttons in [
        (0.05, [1, 0, 0], [0, 1]),
        (0.3, [1, 0, 0], [0, 1]),
        (0.36, [0, 0, 0], [0, 0]),
        (2.0, [0, 0, 0], [0, 0]),
        (2.2, [0, 1, 0], [0, 0]),
    ]:
        got_axes, got_buttons = _scripted_outputs(source, t)
        np.testing.assert_array_equal(got_axes, axes, err_msg=f"t={t}")
        np.testing.assert_array_equal(got_buttons, buttons, err_msg=f"t={t}")


def test_a_script_without_buttons_never_presses_one():
    source = ScriptedJoystickSource([0.0], [[0.3, 0.0, 0.0]])
    axes, buttons = _scripted_outputs(source, 0.05)
    np.testing.assert_array_equal(axes, [0.3, 0.0, 0.0])
    np.testing.assert_array_equal(buttons, np.zeros(NUM_BUTTONS))


@pytest.mark.parametrize("times", [[0.0, 0.0], [1.0, 0.5], [0.0, 1.0, 1.0]])
def test_scripted_source_rejects_times_that_do_not_increase(times):
    with pytest.raises(ValueError, match="increase"):
        ScriptedJoystickSource(times, np.zeros((len(times), 3)))


# -- keyboard source ----------------------------------------------------------------------------------
def test_a_key_press_deflects_its_axis_for_hold_time_then_the_axes_return_to_zero(meshcat):
    meshcat.DeleteAddedControls()
    hold, period = 0.3, 0.02
    source = MeshcatKeyboardJoystickSource(meshcat, hold_time=hold, period=period)
    context = source.CreateDefaultContext()
    simulator = Simulator(source, context)
    axes = source.GetOutputPort("axes")
    simulator.AdvanceTo(0.105)  # polls at 0, 0.02, ..., 0.1
    np.testing.assert_array_equal(axes.Eval(context), np.zeros(3))
    _press(meshcat, "KeyD")  # axis 1, direction -1
    simulator.AdvanceTo(0.125)  # the poll at 0.12 sees the click
    np.testing.assert_array_equal(axes.Eval(context), [0.0, -1.0, 0.0])
    simulator.AdvanceTo(0.12 + hold - 0.005)
    np.testing.assert_array_equal(axes.Eval(context), [0.0, -1.0, 0.0])
    simulator.AdvanceTo(0.12 + hold + 0.01)
    np.testing.assert_array_equal(axes.Eval(context), np.zeros(3))
    np.testing.assert_array_equal(source.GetOutputPort("buttons").Eval(context), np.zeros(NUM_BUTTONS))


def test_every_default_key_drives_its_axis_and_direction(meshcat):
    meshcat.DeleteAddedControls()
    source = MeshcatKeyboardJoystickSource(meshcat, hold_time=0.05, period=0.02)
    context = source.CreateDefaultContext()
    simulator = Simulator(source, context)
    t = 0.005
    simulator.AdvanceTo(t)
    for key, (axis, direction) in DEFAULT_KEYS.items():
        _press(meshcat, key)
        t += 0.02
        simulator.AdvanceTo(t)
        expected = np.zeros(3)
        expected[axis] = direction
        np.testing.assert_array_equal(source.GetOutputPort("axes").Eval(context), expected, err_msg=key)
        t += 0.1  # let it expire
        simulator.AdvanceTo(t)
        np.testing.assert_array_equal(source.GetOutputPort("axes").Eval(context), np.zeros(3), err_msg=key)


def test_opposite_keys_cancel_and_mode_and_abort_keys_press_their_buttons(meshcat):
    meshcat.DeleteAddedControls()
    source = MeshcatKeyboardJoystickSource(meshcat, hold_time=0.2, period=0.02)
    context = source.CreateDefaultContext()
    simulator = Simulator(source, context)
    simulator.AdvanceTo(0.005)
    for key in ("KeyW", "KeyS", "KeyE", MODE_SWITCH_KEY, ABORT_KEY):
        _press(meshcat, key)
    simulator.AdvanceTo(0.025)
    np.testing.assert_array_equal(source.GetOutputPort("axes").Eval(context), [0.0, 0.0, 1.0])
    buttons = np.zeros(NUM_BUTTONS)
    buttons[MODE_SWITCH_BUTTON] = buttons[ABORT_BUTTON] = 1.0
    np.testing.assert_array_equal(source.GetOutputPort("buttons").Eval(context), buttons)
    simulator.AdvanceTo(0.25)
    np.testing.assert_array_equal(source.GetOutputPort("buttons").Eval(context), np.zeros(NUM_BUTTONS))


def test_a_second_press_of_a_key_extends_its_deflection(meshcat):
    meshcat.DeleteAddedControls()
    source = MeshcatKeyboardJoystickSource(meshcat, hold_time=0.1, period=0.02)
    context = source.CreateDefaultContext()
    simulator = Simulator(source, context)
    simulator.AdvanceTo(0.005)
    _press(meshcat, "KeyA")
    simulator.AdvanceTo(0.025)  # seen at 0.02
    simulator.AdvanceTo(0.085)
    _press(meshcat, "KeyA")
    simulator.AdvanceTo(0.105)  # seen at 0.1
    simulator.AdvanceTo(0.19)  # past 0.02 + hold, within 0.1 + hold
    np.testing.assert_array_equal(source.GetOutputPort("axes").Eval(context), [0.0, 1.0, 0.0])


def test_the_keyboard_axes_return_to_zero_after_hold_time_even_between_polls(meshcat):
    meshcat.DeleteAddedControls()
    source = MeshcatKeyboardJoystickSource(meshcat, hold_time=0.05, period=0.5)  # slow polling
    context = source.CreateDefaultContext()
    simulator = Simulator(source, context)
    _press(meshcat, "KeyW")
    simulator.AdvanceTo(0.01)  # the poll at t = 0 saw the press
    np.testing.assert_array_equal(source.GetOutputPort("axes").Eval(context), [1.0, 0.0, 0.0])
    simulator.AdvanceTo(0.3)  # hold_time is over; the next poll is at 0.5
    np.testing.assert_array_equal(source.GetOutputPort("axes").Eval(context), np.zeros(3))


# -- gamepad source -------------------------------------------------------------------------------------
def test_a_meshcat_without_a_gamepad_gives_zero_axes_and_buttons():
    meshcat = Meshcat(MeshcatParams(port=0))
    assert meshcat.GetGamepad().index is None
    source = MeshcatGamepadJoystickSource(meshcat)
    context = source.CreateDefaultContext()
    np.testing.assert_array_equal(source.GetOutputPort("axes").Eval(context), np.zeros(3))
    np.testing.assert_array_equal(source.GetOutputPort("buttons").Eval(context), np.zeros(NUM_BUTTONS))


def test_gamepad_sticks_map_to_the_joystick_axes_with_y_axes_inverted():
    meshcat = Meshcat(MeshcatParams(port=0))
    page = ConnectedPage(meshcat)  # noqa: F841 (the open tab)
    _set_gamepad(meshcat, axes=[0.5, -0.25, 0.9, 0.75], buttons=[1.0, 0.2, 1.0])
    assert meshcat.GetGamepad().index == 0
    source = MeshcatGamepadJoystickSource(meshcat)
    context = source.CreateDefaultContext()
    # axes 0, 1, 3 with signs +, -, - (stick up is negative in the Gamepad API); axis 2 unused.
    np.testing.assert_allclose(source.GetOutputPort("axes").Eval(context), [0.5, 0.25, -0.75])
    # button 0 is the mode switch, button 1 abort (0.2 is not a press); button 2 is ignored.
    np.testing.assert_array_equal(source.GetOutputPort("buttons").Eval(context), [1.0, 0.0])


def test_a_gamepad_with_too_few_axes_gives_zero_axes():
    meshcat = Meshcat(MeshcatParams(port=0))
    page = ConnectedPage(meshcat)  # noqa: F841 (the open tab)
    _set_gamepad(meshcat, axes=[1.0, 1.0], buttons=[0.0, 1.0])
    source = MeshcatGamepadJoystickSource(meshcat)
    context = source.CreateDefaultContext()
    np.testing.assert_array_equal(source.GetOutputPort("axes").Eval(context), np.zeros(3))
    np.testing.assert_array_equal(source.GetOutputPort("buttons").Eval(context), [0.0, 1.0])


# -- bad samples: no command, counted ------------------------------------------------------------
@pytest.mark.parametrize(
    "axes, kind",
    [
        ([np.nan, 0.5, 0.0], "axes_nonfinite"),
        ([0.0, np.inf, 0.0], "axes_nonfinite"),
        ([0.0, 0.0, -1e300], "axes_out_of_range"),
        ([1.5, 0.0, 0.0], "axes_out_of_range"),
    ],
)
@pytest.mark.parametrize("mode_button", [0.0, 1.0])
def test_a_bad_axis_sample_is_no_command_in_either_mode_and_counted(axes, kind, mode_button):
    joystick = Joystick()
    context = _joystick_context(joystick, [0.0, 0.0, 0.0], buttons=[mode_button, 0.0])
    _periodic_update(joystick, context)
    joystick.GetInputPort("axes").FixValue(context, np.array(axes))
    for _ in range(3):
        _periodic_update(joystick, context)
    np.testing.assert_array_equal(joystick.GetOutputPort("axes").Eval(context), np.zeros(3))
    np.testing.assert_array_equal(joystick.GetOutputPort("twist").Eval(context), np.zeros(6))
    assert joystick.GetOutputPort("faults").Eval(context) == {kind: 3}


@pytest.mark.parametrize("buttons", [[np.nan, 0.0], [0.0, np.nan], [2.0, 0.0], [0.0, -1.0]])
def test_a_bad_button_reads_as_not_pressed_and_is_counted(buttons):
    joystick = Joystick()
    context = _joystick_context(joystick, [0.5, 0.0, 0.0], buttons=buttons)
    _periodic_update(joystick, context)
    assert _mode(joystick, context) == TRANSLATION
    assert joystick.GetOutputPort("abort").Eval(context)[0] == 0.0
    assert joystick.GetOutputPort("faults").Eval(context) == {"buttons_invalid": 1}


def test_a_good_stream_counts_no_fault():
    joystick = Joystick()
    context = _joystick_context(joystick, [0.3, -1.0, 1.0], buttons=[1.0, 0.0])
    Simulator(joystick, context).AdvanceTo(10.5 * PERIOD)
    assert joystick.GetOutputPort("faults").Eval(context) == {}


@given(
    st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1.0, 1.0)), min_size=3, max_size=3),
    st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, 1.0])), min_size=2, max_size=2),
)
@settings(max_examples=200, deadline=None)
def test_any_joystick_sample_gives_a_finite_twist_within_the_speed_limits(axes, buttons):
    joystick = Joystick(max_linear_speed=0.1, max_angular_speed=0.5)
    context = _joystick_context(joystick, axes, buttons=buttons)
    _periodic_update(joystick, context)
    twist = joystick.GetOutputPort("twist").Eval(context)
    assert np.all(np.isfinite(twist)) and np.all(np.abs(twist[:3]) <= 0.5) and np.all(np.abs(twist[3:]) <= 0.1)
    assert joystick.GetOutputPort("abort").Eval(context)[0] in (0.0, 1.0)


def test_the_gamepad_goes_silent_when_its_page_closes():
    meshcat = Meshcat(MeshcatParams(port=0))
    page = ConnectedPage(meshcat)
    _set_gamepad(meshcat, axes=[0.9, 0.0, 0.0, 0.0], buttons=[0.0, 0.0])
    source = MeshcatGamepadJoystickSource(meshcat)
    context = source.CreateDefaultContext()
    simulator = Simulator(source, context)
    simulator.AdvanceTo(0.1)
    np.testing.assert_allclose(source.GetOutputPort("axes").Eval(context), [0.9, 0.0, 0.0])
    page.close()  # the tab goes away; Meshcat keeps the last gamepad values
    assert meshcat.GetGamepad().axes[0] == 0.9
    simulator.AdvanceTo(0.11)  # the next evaluation, before the next poll
    np.testing.assert_array_equal(source.GetOutputPort("axes").Eval(context), np.zeros(3))
    simulator.AdvanceTo(2.0)
    np.testing.assert_array_equal(source.GetOutputPort("axes").Eval(context), np.zeros(3))


def test_a_gamepad_sample_with_a_nan_axis_is_no_command():
    meshcat = Meshcat(MeshcatParams(port=0))
    page = ConnectedPage(meshcat)  # noqa: F841 (the open tab)
    _set_gamepad(meshcat, axes=[0.5, float("nan"), 0.0, 0.5], buttons=[float("nan"), 1.0])
    source = MeshcatGamepadJoystickSource(meshcat)
    context = source.CreateDefaultContext()
    np.testing.assert_array_equal(source.GetOutputPort("axes").Eval(context), np.zeros(3))
    np.testing.assert_array_equal(source.GetOutputPort("buttons").Eval(context), [0.0, 1.0])


def test_the_mixer_is_nan_safe_and_an_abort_on_either_source_wins():
    mixer = JoystickMixer()
    context = mixer.CreateDefaultContext()
    mixer.GetInputPort("axes_a").FixValue(context, [np.nan, 0.2, 0.0])
    mixer.GetInputPort("axes_b").FixValue(context, [0.5, 0.0, 0.0])
    mixer.GetInputPort("buttons_a").FixValue(context, [0.0, np.nan])
    mixer.GetInputPort("buttons_b").FixValue(context, [0.0, 1.0])
    np.testing.assert_array_equal(mixer.GetOutputPort("axes").Eval(context), [0.5, 0.0, 0.0])
    np.testing.assert_array_equal(mixer.GetOutputPort("buttons").Eval(context), [0.0, 1.0])
