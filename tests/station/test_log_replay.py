"""An LCM log of a run through a joint-velocity driver, decoded with the ``lcm`` package and Drake's
message types (rates, joint counts, every command within the supervisor's limits), and
``sct-drake replay`` turning it into a Meshcat replay; bad logs are one line and exit 2."""

import drake
import lcm
import numpy as np
import pytest

from sct_drake.cli import main
from sct_drake.control.diff_ik import speed_problem
from sct_drake.errors import OptionError
from sct_drake.scene.plant import make_control_plant
from sct_drake.scene.scenario import load_scenario
from sct_drake.station.log_replay import read_events

SCENARIO = "container_shelf_jaco2_velocity"


def _write_log(path, events):
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for utime, channel, data in events:
        log.write_event(utime, channel, data)
    log.close()


def test_a_missing_file_or_one_that_is_not_an_lcm_log_is_refused_naming_it(tmp_path):
    with pytest.raises(OptionError, match="cannot read the LCM log"):
        read_events(tmp_path / "none.lcmlog")
    text = tmp_path / "notes.txt"
    text.write_text("not a log\n")
    with pytest.raises(OptionError, match="not an LCM log"):
        read_events(text)


@pytest.mark.parametrize("case", ["missing", "not_lcm", "no_status"])
def test_replay_of_a_bad_log_is_one_line_and_exit_2(tmp_path, capsys, case):
    path = tmp_path / "run.lcmlog"
    if case == "not_lcm":
        path.write_bytes(b"\x00" * 64)
    elif case == "no_status":
        signal = drake.lcmt_drake_signal()
        signal.dim, signal.val, signal.coord = 1, [1.0], ["estop"]
        _write_log(path, [(0, "SCT_ESTOP", signal.encode())])
    assert main(["replay", str(path), "--scenario", SCENARIO, "--html", str(tmp_path / "out.html")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0]
    assert {"missing": "cannot read", "not_lcm": "not an LCM log", "no_status": "no status on channel KINOVA_JACO_STATUS"}[case] in err[0]


@pytest.fixture(scope="module")
def jaco_log(tmp_path_factory):
    from sct_drake.apps.simulation import RunOptions, run_simulation

    path = tmp_path_factory.mktemp("log") / "jaco.lcmlog"
    report = run_simulation(load_scenario(SCENARIO), RunOptions(time_limit=15.0, lcm_log=str(path)))
    assert report.success
    return path, report


@pytest.mark.slow
def test_the_logged_streams_have_the_drivers_rate_the_arms_joints_and_every_command_within_the_limits(jaco_log):
    path, report = jaco_log
    scenario = load_scenario(SCENARIO)
    driver = scenario.driver
    statuses, commands = [], []
    for event in lcm.EventLog(str(path), "r"):
        if event.channel == driver.status_channel:
            statuses.append(drake.lcmt_jaco_status.decode(event.data))
        elif event.channel == driver.command_channel:
            commands.append(drake.lcmt_jaco_command.decode(event.data))
    rate = 1.0 / driver.status_period_s
    for messages in (statuses, commands):
        utimes = np.array([m.utime for m in messages]) * 1e-6
        assert (len(messages) - 1) / (utimes[-1] - utimes[0]) == pytest.approx(rate, rel=0.05)
        assert {m.num_joints for m in messages} == {7} and {m.num_fingers for m in messages} == {3}
    control = make_control_plant(scenario)
    speeds = control.plant.GetVelocityUpperLimits()[control.arm_velocity_indices]
    v_last = np.zeros(7)
    for command in commands:
        v = np.asarray(command.joint_velocity)
        assert speed_problem(v, v_last, speeds, driver.max_joint_acceleration, driver.status_period_s) is None
        v_last = v
    assert max(np.abs(c.joint_velocity).max() for c in commands) > 0.1  # the arm was driven, not held
    assert report.lcm_log["messages"] == {driver.status_channel: len(statuses), driver.command_channel: len(commands)}


@pytest.mark.slow
def test_replay_turns_the_log_into_a_meshcat_page_with_a_frame_per_recorded_step(jaco_log, tmp_path, capsys):
    import json

    path, report = jaco_log
    html = tmp_path / "replay.html"
    assert main(["replay", str(path), "--scenario", SCENARIO, "--html", str(html), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["frames"] > 5 * report.sim_time_s  # at least 5 frames per second of the run
    assert result["duration_s"] == pytest.approx(report.sim_time_s, abs=0.05)
    assert result["status"]["rate_hz"] == pytest.approx(100.0, rel=0.05) and result["status"]["num_joints"] == [7]
    assert result["limits"]["outside_limits"] == 0
    page = html.read_text()
    assert page.startswith("<!DOCTYPE html>") or "<html" in page[:200]
    assert "</body>" in page
