"""The intent-conditioned impairment model: each type's statistics against its parameters (on the
pure step, many samples), level none is no deviation, the LeafSystem on fixed inputs (FixValue)."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydrake.systems.analysis import Simulator

from sct_drake.systems.impairments import (
    ABLATION,
    COMBINED,
    EFFORT,
    INTENDED_EFFORT,
    LEVELS,
    MODERATE,
    NOISE,
    NONE,
    OUTPUT,
    PERIOD_S,
    SEVERE,
    TYPES,
    ImpairedInput,
    Impairment,
    NoiseStream,
    delay_steps,
    fatigue_gain,
    impaired_step,
    initial_state,
    single_type,
    types_on,
)
from sct_drake.systems.joystick import ABORT_BUTTON, MODE_SWITCH_BUTTON


def _run(impairment, intents, seed=0):
    """Outputs (n x 6: axes, buttons, hand) and the final state of the pure step over ``intents`` (n x 6)."""
    noise, s, out = NoiseStream(seed), initial_state(impairment), []
    for k, intent in enumerate(intents):
        s = impaired_step(impairment, s, np.asarray(intent, dtype=float), noise(k))
        out.append(s[OUTPUT : OUTPUT + 6].copy())
    return np.array(out), s


def _constant(impairment, seconds, axes=(0.0, 0.0, 0.0), seed=0):
    return _run(impairment, [list(axes) + [0.0, 0.0, 0.0]] * int(round(seconds / PERIOD_S)), seed)


@settings(max_examples=30, deadline=None)
@given(intents=st.lists(st.lists(st.floats(-1, 1), min_size=6, max_size=6), min_size=1, max_size=30), seed=st.integers(0, 2**31))
def test_at_level_none_the_measured_command_is_the_intent_without_deviation(intents, seed):
    out, s = _run(NONE, intents, seed)
    intents = np.array(intents)
    np.testing.assert_allclose(out[:, :3], intents[:, :3], atol=1e-12)
    np.testing.assert_array_equal(out[:, 3:], (intents[:, 3:] >= 0.5).astype(float))
    assert s[EFFORT] == pytest.approx(s[INTENDED_EFFORT])


def test_deviation_scales_the_intended_direction_and_leaks_crosstalk_onto_the_others():
    p = Impairment(gain=0.8, deflection_noise=0.2, crosstalk=0.15)
    out, _ = _constant(p, 200.0, axes=(0.6, 0.0, 0.0))
    along, across = out[:, 0], out[:, 1:3]
    assert along.mean() == pytest.approx(0.8 * 0.6, rel=0.02)
    assert along.std() == pytest.approx(0.2 * 0.8 * 0.6, rel=0.05)
    np.testing.assert_allclose(across.std(axis=0), 0.15 * 0.6, rtol=0.05)
    np.testing.assert_allclose(across.mean(axis=0), 0.0, atol=0.01)
    rest, _ = _constant(p, 5.0)
    np.testing.assert_array_equal(rest[:, :3], 0.0)  # a hand at rest deviates nowhere


def test_tremor_rms_matches_its_amplitude_and_its_spectrum_peaks_at_its_frequency():
    p = Impairment(tremor_rms=0.1, tremor_hz=8.0, tremor_bandwidth_hz=2.0)
    out, _ = _constant(p, 300.0)
    x = out[1000:, 0]
    assert np.sqrt(np.mean(x**2)) == pytest.approx(0.1, rel=0.08)
    spectrum = np.abs(np.fft.rfft(x - x.mean())) ** 2
    frequencies = np.fft.rfftfreq(len(x), PERIOD_S)
    smooth = np.convolve(spectrum, np.ones(200) / 200, mode="same")
    assert frequencies[np.argmax(smooth)] == pytest.approx(8.0, abs=0.7)


def test_spasms_come_at_their_rate_for_their_duration_along_the_intended_direction():
    p = Impairment(spasm_per_min=20.0, spasm_s=0.4, spasm_amplitude=0.5)
    out, _ = _constant(p, 900.0, axes=(0.0, 0.3, 0.0))
    burst = out[:, 1] > 0.3 + 1e-9
    onsets = int(np.sum(burst[1:] & ~burst[:-1]) + burst[0])
    busy_minutes = burst.mean() * 15.0
    expected = 20.0 * (15.0 - busy_minutes)  # no onset while a burst lasts
    assert onsets == pytest.approx(expected, rel=0.2)
    assert burst.sum() * PERIOD_S / onsets == pytest.approx(0.4, abs=0.02)
    np.testing.assert_allclose(out[burst, 1], 0.8)
    np.testing.assert_array_equal(out[:, [0, 2]], 0.0)


@given(range_max=st.floats(0.05, 1.0), axes=st.lists(st.floats(-1, 1), min_size=3, max_size=3))
@settings(max_examples=30, deadline=None)
def test_reduced_range_caps_every_axis_and_leaves_smaller_deflections(range_max, axes):
    out, _ = _constant(Impairment(range_max=range_max), 0.05, axes=axes)
    np.testing.assert_allclose(out[-1, :3], np.clip(axes, -range_max, range_max), atol=1e-12)


@pytest.mark.parametrize("delay_s", [0.05, 0.3, 0.6])
def test_the_delay_shifts_the_command_by_its_length(delay_s):
    rng = np.random.default_rng(0)
    axes = np.repeat(rng.uniform(-1, 1, (40, 3)), 5, axis=0)
    out, _ = _run(Impairment(delay_s=delay_s), np.hstack([axes, np.zeros((len(axes), 3))]))
    shift = delay_steps(Impairment(delay_s=delay_s))
    np.testing.assert_allclose(out[shift:, :3], axes[: len(axes) - shift], atol=1e-12)
    assert (shift + 1) * PERIOD_S == pytest.approx(delay_s)


def test_fatigue_lowers_the_gain_over_the_trial_down_to_its_floor():
    p = Impairment(gain=1.0, fatigue_per_min=0.5)
    out, _ = _constant(p, 180.0, axes=(1.0, 0.0, 0.0))
    for t in (0.0, 30.0, 60.0, 150.0):
        assert out[int(t / PERIOD_S), 0] == pytest.approx(fatigue_gain(p, t), abs=1e-9)
    assert fatigue_gain(p, 30.0) == pytest.approx(0.75) and fatigue_gain(p, 150.0) == pytest.approx(0.3)


def test_an_intended_press_is_doubled_with_its_probability_and_spurious_presses_come_at_their_rates():
    p = Impairment(near_press_p=0.3, near_press_gap_s=0.2, press_s=0.1)
    cycle = [[0, 0, 0, 1, 0, 0]] * 10 + [[0, 0, 0, 0, 0, 0]] * 90  # one intended 0.1 s press a second
    out, _ = _run(p, cycle * 2000)
    presses = out[:, 3 + MODE_SWITCH_BUTTON].reshape(2000, 100)
    doubled = presses[:, 10:].max(axis=1)
    assert doubled.mean() == pytest.approx(0.3, abs=0.035)
    assert np.all(presses[doubled == 1, 30:40] == 1.0)  # press ends at 0.1 s, the second 0.2 s later
    spurious = Impairment(mode_press_per_min=30.0, abort_press_per_min=12.0, press_s=0.1)
    out, _ = _constant(spurious, 1200.0)
    for button, rate in ((MODE_SWITCH_BUTTON, 30.0), (ABORT_BUTTON, 12.0)):
        b = out[:, 3 + button]
        onsets = int(np.sum((b[1:] == 1) & (b[:-1] == 0)))
        assert onsets == pytest.approx(rate * 20.0 * (1 - b.mean()), rel=0.15)


def test_intended_effort_counts_the_intent_and_not_the_tremor():
    out, s = _constant(Impairment(tremor_rms=0.2), 10.0, axes=(0.5, 0.0, 0.0))
    assert s[INTENDED_EFFORT] == pytest.approx(0.5 * 10.0)
    assert s[EFFORT] > s[INTENDED_EFFORT]
    _, rest = _constant(Impairment(tremor_rms=0.2), 10.0)
    assert rest[INTENDED_EFFORT] == 0.0 < rest[EFFORT]


def test_each_ablation_level_has_one_type_on_and_the_combined_levels_all():
    assert set(LEVELS) == set(COMBINED) | set(ABLATION)
    assert types_on(NONE) == []
    for kind in TYPES:
        assert types_on(LEVELS[f"{kind}_moderate"]) == [kind]
    assert types_on(MODERATE) == types_on(SEVERE) == list(TYPES)
    for key in ("deflection_noise", "crosstalk", "tremor_rms", "spasm_per_min", "delay_s", "fatigue_per_min", "near_press_p"):
        assert getattr(NONE, key) == 0.0 < getattr(MODERATE, key) < getattr(SEVERE, key)
    assert NONE.range_max > MODERATE.range_max > SEVERE.range_max and NONE.gain > MODERATE.gain > SEVERE.gain
    with pytest.raises(ValueError, match="unknown impairment type"):
        single_type("cramp")
    for bad in ({"tremor_rms": 0.1, "tremor_hz": 20.0}, {"delay_s": math.nan}, {"range_max": 0.0}, {"near_press_p": 1.5}, {"gain": -1}):
        with pytest.raises(ValueError):
            Impairment(**bad)


def _drive(impairment, seed, steps, axes, buttons=(0.0, 0.0), hand=1.0):
    system = ImpairedInput(impairment, seed)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    system.GetInputPort("intended_axes").FixValue(context, np.asarray(axes, dtype=float))
    system.GetInputPort("intended_buttons").FixValue(context, np.asarray(buttons, dtype=float))
    system.GetInputPort("intended_hand").FixValue(context, [hand])
    simulator.AdvanceTo(steps * PERIOD_S)
    return system, context


def test_the_system_outputs_the_pure_steps_outputs_for_a_seed():
    system, context = _drive(SEVERE, 7, 120, (0.4, -0.2, 0.1), (1.0, 0.0))
    expected, s = _run(SEVERE, [[0.4, -0.2, 0.1, 1.0, 0.0, 1.0]] * 120, seed=7)
    np.testing.assert_allclose(system.GetOutputPort("axes").Eval(context), expected[-1, :3])
    np.testing.assert_array_equal(system.GetOutputPort("buttons").Eval(context), expected[-1, 3:5])
    assert system.GetOutputPort("hand").Eval(context)[0] == 1.0
    assert system.GetOutputPort("intended_effort").Eval(context)[0] == pytest.approx(s[INTENDED_EFFORT])
    assert system.GetOutputPort("effort").Eval(context)[0] == pytest.approx(s[EFFORT])


def test_a_nonfinite_intent_is_no_command_and_the_outputs_stay_in_range():
    system, context = _drive(SEVERE, 1, 50, (np.nan, np.inf, -np.inf), (np.nan, 2.0))
    axes = system.GetOutputPort("axes").Eval(context)
    assert np.all(np.isfinite(axes)) and np.all(np.abs(axes) <= 1.0)
    assert set(system.GetOutputPort("buttons").Eval(context)) <= {0.0, 1.0}


def test_a_seed_gives_the_same_command_and_another_seed_another():
    a, _ = _constant(SEVERE, 3.0, axes=(0.3, 0.0, -0.3), seed=42)
    b, _ = _constant(SEVERE, 3.0, axes=(0.3, 0.0, -0.3), seed=42)
    c, _ = _constant(SEVERE, 3.0, axes=(0.3, 0.0, -0.3), seed=43)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert len(NoiseStream(0)(0)) == NOISE


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    intent=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=6, max_size=6),
    level=st.sampled_from(sorted(LEVELS)),
    seed=st.integers(0, 2**31),
)
def test_every_level_keeps_the_outputs_finite_in_range_and_the_buttons_binary(intent, level, seed):
    out, _ = _run(LEVELS[level], [intent] * 30, seed)
    assert np.all(np.isfinite(out)) and np.all(np.abs(out[:, :3]) <= 1.0)
    assert set(np.unique(out[:, 3:])) <= {0.0, 1.0}
