"""Closed-loop simulations of the four tasks, driven by the Automaton (issue 5's must-show)."""

import json

import pytest

from sct_drake.cli import main
from sct_drake.scenario import load_scenario
from sct_drake.simulation import run_simulation

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def reports():
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = run_simulation(load_scenario(name), name=name)
        return cache[name]

    return get


@pytest.mark.parametrize("name", ["mug_table", "container_shelf"])
def test_cylinder_is_lifted_at_least_5_cm_and_held_2_s(name, reports):
    report = reports(name)
    assert report.activated and report.feasible
    assert report.states[-1] == "completed"
    assert report.details["lift_height_m"] >= 0.05  # the minimum over the 2 s hold after the lift
    assert report.success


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


def test_simulate_command_prints_the_design_json(capsys):
    assert main(["simulate", "drawer_v", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    for key in ("activated", "feasible", "success", "states", "sim_time_s", "wall_time_s", "realtime_factor", "reason"):
        assert key in result
    assert result["success"] and result["realtime_factor"] > 0
