"""Refusals and states in words: body labels as phrases from the model and body names, reasons of
every kind as one sentence with the failed step first, the state machine's status as captions."""

import pytest

from sct_drake.station.explanation import Caption, body_phrase, describe_reason, describe_status, joint_phrase


@pytest.fixture(scope="module")
def handles(planning_models):
    return planning_models("container_sideboard").handles


@pytest.mark.parametrize(
    "label, words",
    [
        ("edan::edan_finger_a", "the hand's finger"),  # a hand body: the model's name and the index dropped
        ("edan::edan_thumb", "the hand's thumb"),
        ("edan::edan_link_4", "the arm's link 4"),  # "link" names no part: its index stays
        ("shelf::sideboard", "the shelf's sideboard"),
        ("shelf::shelf", "the shelf"),  # the model's main body
        ("wheelchair::wheelchair_base", "the wheelchair's base"),
        ("virtual_walls::virtual_walls", "the virtual walls"),
    ],
)
def test_a_body_label_reads_as_words_from_the_model_and_body_names(handles, label, words):
    assert body_phrase(label, handles) == words


def test_the_words_every_body_of_a_robot_starts_with_are_left_out(planning_models):
    handles = planning_models("container_sideboard_jaco2").handles  # a robot named jaco2, its bodies j2s7s300_link_...
    assert body_phrase("jaco2::j2s7s300_link_finger_1", handles) == "the hand's finger"
    assert body_phrase("jaco2::j2s7s300_link_4", handles) == "the arm's link 4"


@pytest.mark.parametrize(
    "label, words",
    [
        ("drawer_cabinet::drawer", "the drawer cabinet's drawer"),
        ("drawer_cabinet::cabinet", "the drawer cabinet"),  # the end of the model's name: the whole model
        ("kinova::kinova_link_finger_1", "the kinova's finger"),  # without the scene: the model's name is the owner
        ("mug::handle", "the mug's handle"),
    ],
)
def test_labels_of_robots_and_objects_never_seen_read_as_words_too(label, words):
    assert body_phrase(label) == words


def test_a_collision_reads_as_what_would_hit_what_at_which_step(handles):
    reason = {
        "kind": "collision",
        "detail": "edan::edan_finger_a penetrates shelf::sideboard by 2.6 mm",
        "bodies": ["edan::edan_finger_a", "edan::edan_thumb", "shelf::sideboard"],
    }
    assert describe_reason(reason, "A1", handles) == "A1: the hand's finger would hit the shelf's sideboard"


def test_the_moving_robot_body_comes_first_and_the_controller_path_is_said(handles):
    reason = {"kind": "collision", "detail": "shelf::sideboard penetrates edan::edan_link_5 by 1.0 mm on the controller's path", "bodies": []}
    assert describe_reason(reason, "A2", handles) == "A2: the arm's link 5 would hit the shelf's sideboard on the controller's path"


def test_a_near_miss_within_the_clearance_reads_as_passing_within(handles):
    reason = {"kind": "collision", "detail": "edan::edan_link_3 within 4.0 mm of virtual_walls::virtual_walls (arm clearance 15 mm)"}
    assert describe_reason(reason, None, handles) == "the arm's link 3 would pass within 4.0 mm of the virtual walls"


def test_joint_limits_name_the_joints_with_their_index(handles):
    one = {"kind": "joint_limit", "detail": "edan_joint_3 outside its limits", "bodies": []}
    two = {"kind": "joint_limit", "detail": "edan_joint_3, edan_joint_5 at its limit; EE 12 mm off the path", "bodies": []}
    assert describe_reason(one, "A2", handles) == "A2: the arm's joint 3 would reach its limit"
    assert describe_reason(two, "A1", handles) == "A1: the arm's joint 3 and the arm's joint 5 would reach their limits"
    assert joint_phrase("edan_joint_3") == "joint edan_joint_3"  # without the scene


def test_unreachable_singular_and_unknown_reasons_keep_their_detail(handles):
    unreachable = describe_reason({"kind": "unreachable", "detail": "EE 30 mm / 0.10 rad off the path"}, "A2", handles, via="grasp")
    assert unreachable == "A2: the hand cannot reach the via point 'grasp' from here (EE 30 mm / 0.10 rad off the path)"
    singular = describe_reason({"kind": "singularity", "detail": "manipulability 0.002"}, "A1", handles)
    assert singular == "A1: the arm would pass through a singular posture (manipulability 0.002)"
    other = describe_reason({"kind": "no_hand", "detail": "the mug task grasps, and the robot has no hand joints"}, "A1")
    assert other == "A1: the mug task grasps, and the robot has no hand joints"


def _status(**fields):
    status = {
        "mode": "DEFAULT",
        "activations": 0,
        "completed": 0,
        "visited": [],
        "reason": None,
        "sct_state": None,
        "task": None,
        "activation_latency_s": None,
        "refinement_ready_s": None,
        "refinement_pending": False,
    }
    status.update(fields)
    return status


def test_the_status_captions_say_the_mode_the_state_a_refusal_and_a_completion(handles):
    assert describe_status(_status(), control_mode="translation") == Caption(
        "DEFAULT: you move the hand (translation)", "near an object, its task is checked before shared control starts", "default"
    )
    active = describe_status(_status(mode="ACTIVE", sct_state="grasp", task="mug", activation_latency_s=0.012, refinement_pending=True))
    assert active.headline == "ACTIVE: mug task, state 'grasp'" and "refining the region (B3-B4)" in active.detail
    assert active.kind == "active" and "12 ms" in active.detail
    reason = {
        "kind": "collision",
        "detail": "edan::edan_finger_a penetrates shelf::sideboard by 2.6 mm",
        "bodies": [],
        "task": "container",
        "failed_step": "A1",
    }
    refused = describe_status(_status(reason=reason, activation_latency_s=0.005), handles)
    assert refused == Caption(
        "REFUSED: shared control stays off for the container (checked in 5 ms)",
        "A1: the hand's finger would hit the shelf's sideboard",
        "refused",
        about="the shelf's sideboard",
    )
    done = describe_status(_status(completed=1, visited=["approach", "lift", "completed"]), task="mug")
    assert done == Caption("DEFAULT: the mug task was completed", "approach > lift > completed", "completed")
    aborted = describe_status(_status(visited=["approach", "aborted"]), task="mug")
    assert aborted.headline == "DEFAULT: the mug task was aborted" and aborted.kind == "aborted"


def test_the_caption_says_when_the_virtual_walls_hold_the_arm():
    walls = {"held_s": 0.4, "count": 1, "holding": True, "pair": ["virtual_walls::torso_wall", "edan::edan_link_3"], "distance_m": 0.021}
    held = describe_status(_status(walls=walls, visited=["approach", "aborted"]), task="mug")
    assert held == Caption(
        "DEFAULT: the virtual walls hold the arm",
        "moving on would bring edan::edan_link_3 within 2.1 cm of virtual_walls::torso_wall; move another way to go on",
        "walls",
    )
    released = describe_status(_status(walls=dict(walls, holding=False), visited=["approach", "aborted"]), task="mug")
    assert released.kind == "aborted"
