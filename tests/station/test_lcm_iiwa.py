"""A torque arm behind drake-iiwa-driver's messages (``!IiwaLcm``), over ``memq://`` and log files
only: the driver block's control modes, and a run's log with both streams at the driver's rate
and the robot's joint count (the runs against the direct ones: tests/station/test_lcm_driver.py)."""

import drake
import numpy as np
import pytest

from sct_drake.scene.drivers import IiwaLcm
from sct_drake.scene.scenario import ScenarioError, load_scenario, load_scenario_from_string, replace
from sct_drake.station.log_replay import log_report, read_events

MUG = load_scenario("mug_table")


@pytest.mark.parametrize(("mode", "problem"), [("position_and_torque", None), ("torque", None), ("position", "control_mode"), ("", "control_mode")])
def test_an_iiwa_driver_block_takes_position_and_torque_or_torque(mode, problem):
    text = open(MUG.source).read() + f"\ndriver: !IiwaLcm {{control_mode: '{mode}'}}\n"
    if problem is None:
        assert load_scenario_from_string(text).driver.control_mode == mode
    else:
        with pytest.raises(ScenarioError, match="driver.control_mode"):
            load_scenario_from_string(text)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["position_and_torque", "torque"])
def test_an_iiwa_runs_log_has_both_streams_at_the_drivers_rate_with_every_joint(tmp_path, mode):
    from sct_drake.apps.simulation import RunOptions, run_simulation

    path = tmp_path / "iiwa.lcmlog"
    scenario = replace(MUG, driver=IiwaLcm(control_mode=mode))
    report = run_simulation(scenario, RunOptions(time_limit=3.0, lcm_log=str(path)))
    assert report.supervisor["holds"] == 0 and report.driver["timeouts"] == 0
    events = read_events(path)
    result, statuses = log_report(events, scenario, path=path)
    nq = len(statuses[0].joint_position_measured)
    assert result["status"]["rate_hz"] == pytest.approx(200.0, rel=0.05) and result["status"]["num_joints"] == [nq]
    assert result["command"]["rate_hz"] == pytest.approx(250.0, rel=0.05) and result["command"]["num_torques"] == [nq]
    commands = [drake.lcmt_iiwa_command.decode(data) for _, channel, data in events if channel == "IIWA_COMMAND"]
    positions = {c.num_joints for c in commands}
    assert positions == ({nq} if mode == "position_and_torque" else {0})  # torque mode sends no positions
    assert max(np.abs(c.joint_torque).max() for c in commands) > 0.0
