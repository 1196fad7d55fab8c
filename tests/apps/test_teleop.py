"""`sct-drake teleop`: it serves the page over HTTP (with its token), keyboard keys move the
end-effector and drive a task to completion, and the page says what each key does and what the
robot decides. The sessions here take their input through a ``LiveGate`` (``gate.inject``: the
checks a browser's frame goes through); ``tests/station/test_live_gate.py`` connects real websockets."""

import json
import re
import subprocess
import sys
import time
import urllib.error
import urllib.request

import numpy as np
import pytest
from meshcat_input import drive_teleop, press_key

from sct_drake.apps.teleop import HELP_LINES, KEY_LABELS, make_teleop, start_viewer
from sct_drake.scene.scenario import available_scenarios, load_scenario
from sct_drake.station.live import LiveGate
from sct_drake.station.visualization import HIGHLIGHT_NODE


@pytest.fixture
def meshcat():
    return start_viewer()


@pytest.fixture
def gate(meshcat):
    gate = LiveGate(meshcat)
    yield gate
    gate.close()


def _page_text(session) -> str:
    return " ".join(line.strip() for line in session.status_lines)


@pytest.mark.slow
def test_teleop_prints_its_url_and_answers_http_there():
    process = subprocess.Popen(
        [sys.executable, "-m", "sct_drake.cli", "teleop", "mug_table", "--duration", "60"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        url = None
        deadline = time.monotonic() + 120
        while url is None and time.monotonic() < deadline:
            line = process.stdout.readline()
            if not line:
                break
            match = re.search(r"open (http://\S+) in a browser", line)
            url = match.group(1) if match else None
        assert url, "teleop printed no URL"
        assert re.fullmatch(r"http://127\.0\.0\.1:\d+/\?token=[\w-]+", url), url
        with urllib.request.urlopen(url, timeout=10) as response:
            assert response.status == 200
            assert b"meshcat" in response.read().lower()
        with pytest.raises(urllib.error.HTTPError) as refusal:  # the same page without the token
            urllib.request.urlopen(url.split("?")[0], timeout=10)
        assert refusal.value.code == 403
    finally:
        process.terminate()  # SIGTERM: the session ends with its summary
        assert process.wait(timeout=30) == 0


@pytest.mark.slow
def test_keyboard_keys_move_the_end_effector(meshcat, gate):
    session = make_teleop(load_scenario("container_sideboard"), meshcat, page=gate, back_off=False)  # refused: stays in default mode
    frame = session.built.handles.end_effector_frame
    plant_context = session.built.handles.plant.GetMyContextFromRoot(session.context)
    session.advance(0.5)
    start = frame.CalcPoseInWorld(plant_context).translation()
    for _ in range(8):  # "S" held: axis 0 backward, -x in translation mode
        press_key(gate, "KeyS")
        session.advance(0.25)
    session.advance(1.0)
    moved = frame.CalcPoseInWorld(plant_context).translation() - start
    assert moved[0] < -0.08, moved  # the EE went back
    assert np.linalg.norm(moved[1:]) < 0.03


def test_the_controls_say_what_each_key_and_gamepad_button_does(meshcat, gate):
    make_teleop(load_scenario("container_sideboard"), meshcat, page=gate, back_off=False)
    names = meshcat.GetButtonNames()  # as the page shows them
    assert set(KEY_LABELS.values()) <= set(names)
    assert not set(HELP_LINES) & set(names)  # the help is in the caption box, not dummy buttons
    assert any("gamepad" in line for line in HELP_LINES)
    assert not [name for name in names if name.startswith("joystick ")]  # no raw "joystick KeyW"
    assert set(gate.GetButtonNames()) == set(names)  # every control's clicks are counted by the gate, none by Meshcat


def test_the_page_says_default_before_any_input_when_the_start_is_backed_out_of_activation_distance(meshcat, gate):
    session = make_teleop(load_scenario("mug_table"), meshcat, page=gate)  # the scenario's start is within reach of the mug
    assert _page_text(session).startswith("DEFAULT: you move the hand")
    session.advance(1.0)  # no key pressed
    assert session.status()["mode"] == "DEFAULT"
    assert _page_text(session).startswith("DEFAULT: you move the hand")
    assert not any("ACTIVE" in line for line in meshcat.GetButtonNames())
    assert session.planner.requests == []  # nothing was checked before the user drove there


def test_x_with_no_task_active_says_there_is_nothing_to_abort_and_changes_nothing(meshcat, gate):
    session = make_teleop(load_scenario("mug_table"), meshcat, page=gate)
    session.advance(0.3)
    press_key(gate, "KeyX")
    session.advance(0.3)
    assert _page_text(session).startswith("DEFAULT: nothing to abort") and "no task is active" in _page_text(session)
    assert session.status()["mode"] == "DEFAULT" and "aborted" not in session.status()["visited"]
    session.advance(2.5)  # the notice goes, the status caption is back
    assert _page_text(session).startswith("DEFAULT: you move the hand")


def test_the_checks_caption_waits_for_no_browser(meshcat, gate):
    """The activation latency is the check's own time: showing "checking..." flushes nothing to the
    browser (a slow page would otherwise count in it)."""

    class NoFlush:
        def __init__(self, meshcat):
            self._meshcat = meshcat

        def Flush(self):
            raise AssertionError("the check waited for the browser")

        def __getattr__(self, name):
            return getattr(self._meshcat, name)

    session = make_teleop(load_scenario("mug_table"), meshcat, page=gate, back_off=False)
    session.meshcat = NoFlush(meshcat)
    session.advance(0.5)  # within the activation distance: checked and activated
    assert session.status()["mode"] == "ACTIVE" and session.latencies_s == [session.status()["activation_latency_s"]]


def test_the_caption_says_when_the_session_falls_behind_real_time_and_by_how_much(meshcat, gate):
    session = make_teleop(load_scenario("mug_table"), meshcat, page=gate)
    session.set_lag(0.1)
    assert session.lag_text() == ""
    session.set_lag(1.26)
    assert session.lag_text().startswith("behind real time by 1.3 s")
    assert json.loads(gate.overlay.payload())["extra"] == session.lag_text()
    session.set_lag(0.0)
    assert json.loads(gate.overlay.payload())["extra"] == "" and session.summary(1.0, ended="test")["max_behind_real_time_s"] == 1.26


@pytest.mark.slow
@pytest.mark.parametrize("name", available_scenarios())
def test_every_scenario_starts_teleop_in_default_mode_without_a_check(meshcat, gate, name):
    session = make_teleop(load_scenario(name), meshcat, page=gate)
    session.advance(0.3)
    assert session.status()["mode"] == "DEFAULT" and session.planner.requests == [], _page_text(session)


def test_keyboard_keys_drive_the_mug_task_to_completion_with_its_check_and_constraints_on_the_page(meshcat, gate):
    session = make_teleop(load_scenario("mug_table"), meshcat, page=gate)
    refined = drive_teleop(session, "mug", lambda s: s["mode"] == "ACTIVE" and s["refinement_ready_s"] is not None)
    # While the task is active: its TSR, the refined constraints and the planned path are drawn.
    assert meshcat.HasPath("/drake/planning/refined_constraints/0")
    assert meshcat.HasPath("/drake/planning/tsr_samples/0") and meshcat.HasPath("/drake/planning/path")
    assert _page_text(session).startswith(f"ACTIVE: mug task, state '{refined['sct_state']}'")
    assert "refined region (B3-B4) constrains the hand" in _page_text(session)
    final = drive_teleop(session, "mug", lambda s: s["mode"] == "DEFAULT" and s["completed"])
    assert final["visited"][-1] == "completed"
    assert _page_text(session).startswith("DEFAULT: the mug task was completed")
    assert "approach > pre_grasp > grasp > close_hand > lift > completed" in _page_text(session)
    assert not meshcat.HasPath("/drake/planning/refined_constraints")  # drawn only while the task is active
    kinds = [entry.caption.kind for entry in session.narration.entries]
    assert kinds[0] == "default" and kinds.index("checking") < kinds.index("active") < kinds.index("completed")


def test_a_refusal_is_shown_in_words_with_the_bodies_red_and_the_point_marked(meshcat, gate):
    session = make_teleop(load_scenario("container_sideboard"), meshcat, page=gate, back_off=False)
    session.advance(0.3)
    text = _page_text(session)
    assert text.startswith("REFUSED: shared control stays off for the container")
    assert "A1: the hand's finger would hit the shelf's sideboard" in text
    assert meshcat.HasPath(f"/drake/illustration/shelf/sideboard/{HIGHLIGHT_NODE}/shelf/sideboard_visual")
    assert meshcat.HasPath("/drake/explanation/collision_point/ball")
