"""Why a run failed, in words: every failure of ``simulate`` names its kind (the planner's reason
for a refusal), and the text says when the SCT ran to its end without the task's criterion."""

import pytest

from sct_drake.apps.outcome import failure_reason

LIFT = {"kind": "lift", "height_m": 0.05, "hold_s": 2.0}
OPEN = {"kind": "open", "distance_m": 0.1}
GRASP = {"closure": [0.01, 0.0, 0.02], "normal_force_N": 0.4, "object_weight_N": 2.5}


@pytest.mark.parametrize(
    ("activated", "details", "grasp", "spec", "kind", "words"),
    [
        (
            True,
            {"collision": {"time_s": 3.2, "pairs": ["edan_link_2 / walls::left"]}, "completed": False},
            None,
            LIFT,
            "collision",
            "edan_link_2 / walls::left at 3.20 s",
        ),
        (False, {"completed": False}, None, LIFT, "never_activated", "never came within"),
        (
            True,
            {"completed": False, "stuck_in": "pre_grasp", "at_rest_s": 6.5},
            None,
            LIFT,
            "stuck",
            "'pre_grasp' short of its goal (at rest from 6.5 s)",
        ),
        (True, {"completed": True, "grasped": False, "lift_height_m": 0.0}, GRASP, LIFT, "no_grasp", "fingers closed 0% at least"),
        (
            True,
            {"completed": True, "grasped": True, "lift_height_m": 0.012},
            GRASP,
            LIFT,
            "object_dropped",
            "only 1.2 cm up (the template asks 5 cm for 2 s)",
        ),
        (True, {"completed": True, "drawer_opening_m": 0.018}, None, OPEN, "drawer_not_opened", "opened 1.8 cm of the 10 cm asked"),
        (True, {"completed": True, "drawer_opening_m": 0.12, "hand_released": False}, None, OPEN, "hand_not_released", "did not let go"),
    ],
)
def test_each_way_a_run_can_fail_has_its_kind_and_says_what_happened(activated, details, grasp, spec, kind, words):
    reason = failure_reason(activated=activated, details=details, grasp=grasp, spec=spec)
    assert reason["kind"] == kind and words in reason["detail"] and isinstance(reason["bodies"], list)


def test_a_collision_names_both_bodies():
    reason = failure_reason(activated=True, details={"collision": {"time_s": 1.0, "pairs": ["a::x / b::y", "a::x / c::z"]}}, grasp=None, spec=LIFT)
    assert reason["bodies"] == ["a::x", "b::y", "c::z"]


@pytest.mark.slow
def test_a_hand_that_cannot_squeeze_completes_its_sct_but_the_run_fails_with_no_grasp():
    import dataclasses

    from sct_drake.apps.simulation import RunOptions, run_simulation
    from sct_drake.scene.scenario import load_scenario, replace

    scenario = load_scenario("mug_table")
    weak = replace(scenario, robot=dataclasses.replace(scenario.robot, hand_squeeze=[0.0] * len(scenario.robot.hand_squeeze)))
    report = run_simulation(weak, RunOptions(name="weak_hand", time_limit=20.0))
    assert not report.success and report.reason is not None
    assert report.reason["kind"] in ("no_grasp", "object_dropped", "stuck"), report.reason
    lines = report.summary_lines("weak_hand")
    assert any(line.startswith("reason: ") for line in lines)
    if report.states and report.states[-1] == "completed":
        assert "the SCT ran to its last state, but the task's criterion was not met" in lines
