"""Closed-loop simulations of the four tasks, driven by the Automaton."""

import json

import pytest

from sct_drake.apps.simulation import RunOptions, run_simulation
from sct_drake.cli import main
from sct_drake.scene.scenario import load_scenario

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def reports():
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = run_simulation(load_scenario(name), RunOptions(name=name))
        return cache[name]

    return get


@pytest.mark.parametrize("name", ["mug_table", "container_shelf"])
def test_cylinder_is_lifted_at_least_5_cm_and_held_2_s(name, reports):
    report = reports(name)
    assert report.activated and report.feasible
    assert report.states[-1] == "completed"
    assert report.details["lift_height_m"] >= 0.05  # the minimum over the 2 s hold after the lift
    # A real grasp: every finger closed part of the way and squeezed far more than the weight.
    assert all(c > 0.1 for c in report.grasp["closure"]) and report.grasp["normal_force_N"] > 5 * report.grasp["object_weight_N"]
    assert report.success and report.to_json()["grasp"] == report.grasp


def test_drawer_h_opens_at_least_10_cm_and_the_hand_lets_go(reports):
    report = reports("drawer_h")
    assert report.details["drawer_opening_m"] >= 0.10
    assert report.details["hand_released"]
    assert report.states[-4:] == ["pull_open", "release", "retreat", "completed"]
    assert report.success


def test_drawer_v_reaches_its_pulled_post_grasp_frame(reports):
    report = reports("drawer_v")
    # The last transition fires only within 0.02 m and 0.15 rad of the post-grasp frame.
    assert report.states[-2:] == ["pull", "completed"]
    assert report.success


def test_container_sideboard_is_never_activated_and_the_reason_is_reported(reports):
    report = reports("container_sideboard")
    assert not report.activated and report.feasible is False and not report.success
    assert report.states == []
    assert report.reason["kind"] == "collision" and "shelf::sideboard" in report.reason["bodies"]


def test_simulate_command_prints_the_design_json_with_both_realtime_factors_and_the_hosts_reference(capsys):
    assert main(["simulate", "drawer_v", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    for key in ("activated", "feasible", "success", "states", "sim_time_s", "wall_time_s", "realtime_factor", "reason"):
        assert key in result
    assert result["success"] and result["realtime_factor"] > 0
    # The CPU-time realtime factor: the same simulated time over the process's CPU time.
    assert result["cpu_time_s"] > 0 and result["cpu_realtime_factor"] == pytest.approx(result["sim_time_s"] / result["cpu_time_s"])
    # This host's pace beside it: the same plant alone, which costs less than the whole loop.
    assert result["host_reference_cpu_realtime_factor"] > result["cpu_realtime_factor"]


@pytest.mark.parametrize(
    "closure, force, real",
    [
        ([0.24, 0.24, 0.24], 110.0, True),
        ([0.0, 0.01, 0.0], 0.24, False),  # wedged in the open hand: no finger moved, a fraction of a newton
        ([0.3, 0.3, 0.02], 80.0, False),  # one finger never closed
        ([0.3, 0.3, 0.3], 1.0, False),  # closed, but resting on the fingers rather than squeezed
        ([], 5.0, True),  # no fingers: the force alone decides
        ([0.5, 0.46, None], 56.0, True),  # a joint held still (open == closed) has no way to close: not judged
        ([0.5, 0.02, None], 56.0, False),  # ... the others still are
    ],
)
def test_a_grasp_is_real_only_if_every_finger_closed_and_squeezed(closure, force, real):
    from sct_drake.apps.outcome import grasp_is_real

    assert grasp_is_real(closure, force, weight=2.45) is real
