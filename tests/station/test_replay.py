"""Replays that explain themselves, and what Meshcat draws for a refusal: the captions are part of
the StaticHtml page, changes are dated where they happened, the bodies of a reason turn red in a
way the StaticHtml keeps (and from the refusal's time on in a recording), the colliding point is
found, and the live URL says how to reach it from elsewhere."""

import base64
import re

import numpy as np
import pytest
from pydrake.geometry import Meshcat, MeshcatParams

from sct_drake.scene.scenario import load_scenario
from sct_drake.station import visualization
from sct_drake.station.diagram import make_posture_hold_diagram
from sct_drake.station.explanation import Caption
from sct_drake.station.replay import OVERLAY_ID, Narration, iframe, with_overlay

PAGE = "<html><body><div id='meshcat-pane'></div><script id=\"embedded-json\"></script></body>\n</html>"
SIDEBOARD = ["edan::edan_finger_a", "shelf::sideboard"]
COPY = f"/drake/illustration/shelf/sideboard/{visualization.HIGHLIGHT_NODE}/shelf/sideboard_visual"
ORIGINAL = "/drake/illustration/shelf/sideboard/shelf/sideboard_visual"


def _commands(page: str) -> bytes:
    """Every command embedded in a StaticHtml page (base64 msgpack blobs), concatenated."""
    return b"".join(base64.b64decode(blob) for blob in re.findall(r"base64,([A-Za-z0-9+/=]+)", page))


@pytest.fixture(scope="module")
def sideboard_scene(planning_models):
    meshcat = Meshcat(MeshcatParams(port=0))
    built = make_posture_hold_diagram(load_scenario("container_sideboard"), meshcat)
    built.diagram.ForcedPublish(built.diagram.CreateDefaultContext())
    return meshcat, planning_models("container_sideboard")


def test_the_overlay_puts_every_caption_into_the_page():
    narration = Narration(title="demo", legend=["red: the bodies of the reason"])
    narration.say(0.0, Caption("DEFAULT: you move the hand", "near an object, ..."))
    narration.say(
        1.5, Caption("REFUSED: shared control stays off for the container", "A1: the hand's finger would hit the shelf's sideboard", "refused")
    )
    page = with_overlay(PAGE, narration)
    assert page.index(f'id="{OVERLAY_ID}"') < page.rindex("</body>")
    for text in ("DEFAULT: you move the hand", "A1: the hand&#x27;s finger would hit the shelf&#x27;s sideboard", "red: the bodies of the reason"):
        assert text in page
    assert "viewer.animator" in page  # the captions follow the animation's time
    with pytest.raises(ValueError, match="no </body>"):
        with_overlay("<html></html>", narration)


def test_the_timeline_merges_a_run_of_paused_captions_into_one_line_with_the_failed_rechecks_and_the_obstacle():
    narration = Narration()
    narration.say(0.0, Caption("DEFAULT: you move the hand"), rechecks=0)
    narration.say(1.0, Caption("ACTIVE: mug task, state 'approach'", "activated", "active"), rechecks=0)
    for k, (t, part) in enumerate([(1.1, "finger"), (1.4, "thumb"), (4.2, "finger")]):
        narration.say(
            t,
            Caption("PAUSED: mug task, state 'approach': the arm holds", f"the hand's {part} would hit the forearm", "paused", about="the forearm"),
            rechecks=3 + 5 * k,
        )
    narration.say(7.4, Caption("ACTIVE: mug task, state 'approach'", "activated", "active"), rechecks=14)
    rows = narration.timeline()
    assert [row["text"] for row in rows] == [
        "  0.0 s  DEFAULT: you move the hand",
        "  1.0 s  ACTIVE: mug task, state 'approach'",
        "1.1-7.4 s PAUSED: 11 re-checks failed, the forearm",
        "  7.4 s  ACTIVE: mug task, state 'approach'",
    ]
    assert (rows[2]["first"], rows[2]["last"]) == (2, 4)  # the row is "now" for each of the three captions


def test_a_replay_opened_at_a_moment_is_paused_there_and_says_how_to_scrub():
    narration = Narration()
    narration.say(0.0, Caption("REFUSED: shared control stays off for the container", "A1: ...", "refused"))
    page = with_overlay(PAGE, narration, start_s=0.05)
    assert 'data-start="0.050"' in page and "opened paused at 0.05 s" in page and "Open Controls (top right) &gt; Animations" in page
    assert "animator.seek(start)" in page and "#&]t=" in page  # #t=SECONDS in the address opens it at another moment
    assert 'data-start=""' in with_overlay(PAGE, narration)


def test_a_caption_holds_until_the_next_and_repeats_are_dropped():
    narration = Narration()
    narration.say(0.0, Caption("a"))
    narration.say(0.5, Caption("a"))
    narration.say(1.0, Caption("b"))
    assert [entry.time_s for entry in narration.entries] == [0.0, 1.0]
    assert narration.caption_at(0.9) == Caption("a") and narration.caption_at(1.0) == Caption("b")


def test_an_observed_change_is_dated_at_the_previous_check():
    narration = Narration()
    default = {"mode": "DEFAULT", "visited": [], "reason": None}
    narration.observe(0.1, default)
    narration.observe(0.2, default)
    narration.observe(0.3, {"mode": "ACTIVE", "task": "mug", "sct_state": "approach", "visited": ["approach"], "reason": None})
    assert [(entry.time_s, entry.caption.kind) for entry in narration.entries] == [(0.0, "default"), (0.2, "active")]


def test_the_highlight_hides_the_body_and_shows_a_red_copy_that_the_static_html_keeps(sideboard_scene):
    meshcat, model = sideboard_scene
    visualization.highlight_bodies(meshcat, SIDEBOARD, model.plant, model.scene_graph)
    assert meshcat.HasPath(COPY)
    commands = _commands(meshcat.StaticHtml())
    # The copy is an object of its own (not a colour on the body's node, lost before the geometry exists).
    assert COPY.encode() in commands and ORIGINAL.encode() in commands
    visualization.highlight_bodies(meshcat, SIDEBOARD, model.plant, model.scene_graph, on=False)


def test_in_a_recording_the_highlight_shows_from_the_refusal_on(sideboard_scene):
    meshcat, model = sideboard_scene
    meshcat.DeleteRecording()
    meshcat.StartRecording(frames_per_second=32.0, set_visualizations_while_recording=False)
    meshcat.StopRecording()
    visualization.highlight_bodies(meshcat, SIDEBOARD, model.plant, model.scene_graph, time_s=0.5)
    meshcat.PublishRecording()
    animation = _commands(meshcat.StaticHtml())
    assert b"set_animation" in animation and b".visible" in animation and COPY.encode() in animation
    meshcat.DeleteRecording()


def test_the_colliding_point_lies_where_the_finger_meets_the_sideboard(sideboard_scene):
    _, model = sideboard_scene
    q = model.plant.GetDefaultPositions()
    point = visualization.collision_point(model, q, None, SIDEBOARD)
    assert point is not None and np.all(np.isfinite(point))
    context = model.plant.CreateDefaultContext()
    finger = model.plant.GetBodyByName("edan_finger_a").EvalPoseInWorld(context).translation()
    assert np.linalg.norm(point - finger) < 0.12  # on the finger (9 cm long), at the sideboard
    assert visualization.collision_point(model, q, None, ["edan::edan_mount", "shelf::sideboard"]) is None  # far apart


def test_a_notebook_iframe_holds_the_page_escaped():
    frame = iframe(PAGE, height=300)
    assert "<iframe srcdoc=" in frame and "&lt;div id=&#x27;meshcat-pane&#x27;&gt;" in frame and "height: 300px" in frame


def test_the_meshcat_url_follows_a_proxy_pattern_or_says_how_to_forward_the_port(monkeypatch):
    monkeypatch.delenv(visualization.URL_PATTERN_VARIABLE, raising=False)
    local = visualization.start_meshcat()
    assert local.web_url().startswith(("http://127.0.0.1:", "http://localhost:")) and "ssh -L" in visualization.url_note(local)
    monkeypatch.setenv(visualization.URL_PATTERN_VARIABLE, "https://hub.example.org/user/me/proxy/{port}/")
    proxied = visualization.start_meshcat()
    assert proxied.web_url() == f"https://hub.example.org/user/me/proxy/{proxied.port()}/"
    assert visualization.url_note(proxied).startswith(f"Meshcat: {proxied.web_url()}")
