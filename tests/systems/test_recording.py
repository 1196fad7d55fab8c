"""Joystick recordings: the CSV format read with one-line errors at load, NaN rows passed on as
run-time faults, the recorder's file replayed to the same samples, and a recorded run with NaN
rows and a 2 s gap that completes the mug task."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from sct_drake.apps.simulation import run_simulation
from sct_drake.scene.joysticks import RecordedJoystick
from sct_drake.scene.scenario import load_scenario
from sct_drake.scene.scenario import replace as replace_fields
from sct_drake.systems.joystick_sources import ScriptedJoystickSource
from sct_drake.systems.recording import HEADER, JoystickRecorder, RecordingError, load_recording

GOOD = "t,axis0,axis1,axis2,mode,abort\n0.0,1,0,0,0,0\n0.02,0.5,-0.5,0,1,0\n"


def _file(tmp_path, text, name="rec.csv"):
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


def test_a_recording_loads_as_times_axes_and_buttons(tmp_path):
    times, axes, buttons = load_recording(_file(tmp_path, GOOD))
    np.testing.assert_array_equal(times, [0.0, 0.02])
    np.testing.assert_array_equal(axes, [[1, 0, 0], [0.5, -0.5, 0]])
    np.testing.assert_array_equal(buttons, [[0, 0], [1, 0]])


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "line 1: the header"),
        ("time,a,b,c,d,e\n0,0,0,0,0,0\n", "line 1: the header"),
        ("t,axis0,axis1,axis2,mode,abort\n", "no samples"),
        ("t,axis0,axis1,axis2,mode,abort\n0.0,1,0,0,0\n", "line 2: 5 fields"),
        ("t,axis0,axis1,axis2,mode,abort\n0.0,1,0,0,0,0,9\n", "line 2: 7 fields"),
        ("t,axis0,axis1,axis2,mode,abort\n0.0,one,0,0,0,0\n", "line 2: a field is not a number"),
        ("t,axis0,axis1,axis2,mode,abort\n0.1,1,0,0,0,0\n0.1,1,0,0,0,0\n", "line 3: time 0.1 s does not increase"),
        ("t,axis0,axis1,axis2,mode,abort\n0.1,1,0,0,0,0\n0.05,1,0,0,0,0\n", "line 3: time 0.05 s does not increase"),
        ("t,axis0,axis1,axis2,mode,abort\nnan,1,0,0,0,0\n", "line 2: time nan is not finite"),
        (b"\x89PNG\r\n\x1a\n\x00\xff", "not a text file"),
    ],
)
def test_a_malformed_recording_is_a_one_line_error_naming_file_and_line(tmp_path, text, message):
    path = _file(tmp_path, text)
    with pytest.raises(RecordingError) as error:
        load_recording(path)
    assert message in str(error.value) and str(path) in str(error.value) and "\n" not in str(error.value)


def test_a_missing_recording_is_a_one_line_error(tmp_path):
    with pytest.raises(RecordingError, match="cannot read"):
        load_recording(tmp_path / "nope.csv")


def test_nan_and_out_of_range_values_load_and_are_left_to_the_run_time_checks(tmp_path):
    _, axes, buttons = load_recording(_file(tmp_path, "t,axis0,axis1,axis2,mode,abort\n0,nan,2.0,0,inf,0\n"))
    assert np.isnan(axes[0, 0]) and axes[0, 1] == 2.0 and np.isinf(buttons[0, 0])


def test_what_the_recorder_writes_loads_back_as_the_samples_it_saw(tmp_path):
    times = np.arange(0.0, 0.5, 0.05)
    axes = np.column_stack([np.sin(times), np.cos(times), -times])
    buttons = np.column_stack([times > 0.2, np.zeros_like(times)]).astype(float)
    builder = DiagramBuilder()
    source = builder.AddSystem(ScriptedJoystickSource(times, axes, buttons))
    recorder = builder.AddSystem(JoystickRecorder(tmp_path / "out.csv", period=0.05))
    builder.Connect(source.GetOutputPort("axes"), recorder.GetInputPort("axes"))
    builder.Connect(source.GetOutputPort("buttons"), recorder.GetInputPort("buttons"))
    Simulator(builder.Build()).AdvanceTo(0.46)
    recorder.close()
    assert (tmp_path / "out.csv").read_text().splitlines()[0] == ",".join(HEADER)
    got_times, got_axes, got_buttons = load_recording(tmp_path / "out.csv")
    np.testing.assert_allclose(got_times, times, atol=1e-4)
    np.testing.assert_allclose(got_axes, axes, atol=1e-5)
    np.testing.assert_array_equal(got_buttons, buttons)


def test_the_recorder_names_a_path_it_cannot_write(tmp_path):
    with pytest.raises(RecordingError, match="cannot write"):
        JoystickRecorder(tmp_path / "missing" / "dir" / "out.csv")


@pytest.mark.slow
def test_a_recording_with_nan_rows_and_a_two_second_gap_completes_the_mug_task(tmp_path):
    rows = [",".join(HEADER)]
    for k in range(1500):  # 30 s at 50 Hz: axis 0 pushed (the progress), as a user would
        t = 0.02 * k
        if 5.0 <= t < 7.0:
            continue  # the gap: silence, so the arm waits
        rows.append(f"{t:.2f},{'nan' if 3.0 <= t < 3.2 else '1'},0,0,0,{'nan' if 8.0 <= t < 8.1 else '0'}")
    recording = load_recording(_file(tmp_path, "\n".join(rows) + "\n"))
    report = run_simulation(replace_fields(load_scenario("mug_table"), joystick=RecordedJoystick.of(*recording)))
    assert report.activated and report.success, report.to_json()
    assert report.faults == {"axes_nonfinite": 20, "buttons_invalid": 10}
    assert report.states[-1] == "completed"


def test_simulate_with_a_malformed_recording_exits_2_with_one_line_before_simulating(tmp_path, capsys):
    from sct_drake.cli import main

    path = _file(tmp_path, "t,axis0,axis1,axis2,mode,abort\n0.0,1,0,0,0\n")
    assert main(["simulate", "mug_table", "--joystick", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "line 2: 5 fields" in err[0] and str(path) in err[0]


def test_a_recording_whose_every_sample_is_at_a_negative_time_is_refused_naming_the_file(tmp_path):
    path = _file(tmp_path, "t,axis0,axis1,axis2,mode,abort\n-2.0,1,0,0,0,0\n-0.5,1,0,0,0,0\n")
    with pytest.raises(RecordingError, match=rf"^{path}: every sample is at a negative time \(the last at -0.5 s\)"):
        load_recording(path)
    times, _, _ = load_recording(_file(tmp_path, "t,axis0,axis1,axis2,mode,abort\n-1.0,1,0,0,0,0\n0.0,1,0,0,0,0\n", "some.csv"))
    assert list(times) == [-1.0, 0.0]  # a row before the start, then ones that play: taken


def test_a_recording_that_starts_after_the_run_ends_is_refused_naming_the_file_and_the_limit(tmp_path):
    from sct_drake.systems.recording import check_recording_plays

    path = _file(tmp_path, "t,axis0,axis1,axis2,mode,abort\n50.0,1,0,0,0,0\n51.0,0,0,0,0,0\n")
    times, _, _ = load_recording(path)
    with pytest.raises(RecordingError, match=rf"^{path}: the first sample is at 50 s, not before the run ends \(--time-limit 40 s\)"):
        check_recording_plays(path, times, 40.0)
    with pytest.raises(RecordingError, match="not before the run ends"):
        check_recording_plays(path, times, 50.0)
    check_recording_plays(path, times, 50.5)


@pytest.mark.slow
def test_a_scenario_naming_its_recording_runs_as_simulate_joystick_with_that_file_does(tmp_path, capsys):
    import json

    from sct_drake.cli import main

    rows = [",".join(HEADER)] + [f"{0.05 * k:.2f},{1 if k < 40 else 0},0,0,0,0" for k in range(60)]
    (tmp_path / "push.csv").write_text("\n".join(rows) + "\n")
    scenario = tmp_path / "mug_recorded.yaml"
    scenario.write_text(open(load_scenario("mug_table").source).read() + "\njoystick: !RecordedJoystick {file: push.csv}\n")
    assert main(["simulate", str(scenario), "--json"]) == 0
    named = json.loads(capsys.readouterr().out)
    assert main(["simulate", "mug_table", "--joystick", str(tmp_path / "push.csv"), "--json"]) == 0
    flag = json.loads(capsys.readouterr().out)
    assert named["sim_time_s"] == pytest.approx(2.95 + 3.0, abs=0.051)  # the last sample, then AFTER_RECORDING_S
    for key in ("activated", "states", "sim_time_s", "success", "faults", "walls_held"):
        assert named[key] == flag[key], key
