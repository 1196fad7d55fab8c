"""The demo's HTML replays render offline in a real headless Chromium: the scene, not a blank page;
the refusal replay shows the bodies of the reason red and says the reason in words; a snapshot of
teleop mid-task shows the refined constraints.

With ``SCT_DRAKE_UPDATE_FIGURES=1`` the screenshots of the refusal replay and of teleop mid-task
are also written to ``diagrams/figures/`` (``refusal_replay.png``, ``teleop_mid_task.png``).
"""

import os
import shutil
import signal
import subprocess
import sys
import tempfile
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMIUM_FLAGS = [
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--use-gl=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
    "--window-size=1200,800",
    # Screenshot once the page has loaded, at the latest after 15 s. (A virtual-time
    # budget never runs out on Meshcat's animated WebGL page: Chromium hangs.)
    "--timeout=15000",
]


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    html = out / "replay.html"
    run = subprocess.run([sys.executable, "-m", "sct_drake.cli", "demo", "--html", str(html)], capture_output=True, text=True, timeout=600)
    return run, html


FIGURES = Path(__file__).resolve().parent.parent.parent / "diagrams" / "figures"


def _chromium(html: Path, *arguments: str) -> subprocess.CompletedProcess:
    if not CHROMIUM:
        message = "Chromium is not installed: apt-get install chromium (.ci/run does; with CI set this fails)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run(
            [CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *arguments, html.as_uri()], capture_output=True, text=True, timeout=120
        )


def _screenshot(html: Path, png: Path, *, figure: str | None = None) -> np.ndarray:
    """The page as Chromium shows it (``figure``: also kept as ``diagrams/figures/<figure>``
    with ``SCT_DRAKE_UPDATE_FIGURES`` set)."""
    import matplotlib.image

    _chromium(html, f"--screenshot={png}")
    assert png.is_file(), "Chromium wrote no screenshot"
    if figure and os.environ.get("SCT_DRAKE_UPDATE_FIGURES"):
        shutil.copyfile(png, FIGURES / figure)
    return matplotlib.image.imread(str(png))[:, :, :3]


class _ElementText(HTMLParser):
    """The text inside the element with a given id (scripts and styles left out)."""

    VOID = {"br", "hr", "img", "input", "meta", "link", "wbr"}

    def __init__(self, element_id: str):
        super().__init__()
        self.element_id, self.depth, self.skip, self.parts = element_id, 0, 0, []

    def handle_starttag(self, tag, attrs):
        if tag in self.VOID:
            return
        if self.depth:
            self.depth += 1
            self.skip += tag in ("script", "style")
        elif dict(attrs).get("id") == self.element_id:
            self.depth = 1

    def handle_endtag(self, tag):
        if self.depth and tag not in self.VOID:
            self.depth -= 1
            self.skip -= tag in ("script", "style") and self.skip > 0

    def handle_data(self, data):
        if self.depth and not self.skip:
            self.parts.append(data)


def _overlay_text(html: Path) -> str:
    """The text of the replay's caption box in the DOM that Chromium built (``--dump-dom``)."""
    dom = _chromium(html, "--dump-dom").stdout
    parser = _ElementText("sct-drake-explanation")
    parser.feed(dom)
    return " ".join(" ".join(parser.parts).split())


def test_demo_ends_with_the_summary_and_the_replay_files(demo_run):
    run, html = demo_run
    assert run.returncode == 0, run.stderr[-2000:]
    assert "success: True" in run.stdout and "shelf::sideboard" in run.stdout
    assert f"replays: {html}" in run.stdout
    assert html.is_file() and html.with_name("replay_sideboard.html").is_file()
    text = html.read_text()
    # Self-contained: the scene and its animation are embedded, no script is fetched from a server.
    assert len(text) > 1_000_000
    assert '<script src="http' not in text and "<script src='http" not in text


def test_replay_screenshot_shows_the_robot_the_wheelchair_and_the_mug(demo_run, tmp_path):
    _, html = demo_run
    pixels = _screenshot(html, tmp_path / "replay.png")
    red, green, blue = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    # Not a blank page: many distinct colours.
    assert len(np.unique((pixels * 31).astype(int).reshape(-1, 3), axis=0)) > 200
    mug = (red > 0.6) & (green < 0.3) & (blue < 0.3)  # the red mug
    robot = (blue > 0.4) & (red < 0.35) & (blue - red > 0.2)  # the arm's blue joints
    wheels = (red < 0.08) & (green < 0.08) & (blue < 0.08)  # the black wheels
    assert mug.sum() > 50, "no mug pixels"
    assert robot.sum() > 500, "no robot pixels"
    assert wheels.sum() > 2000, "no wheelchair pixels"


def test_sideboard_replay_screenshot_shows_the_bodies_of_the_reason_in_red(demo_run, tmp_path):
    _, html = demo_run
    pixels = _screenshot(html.with_name("replay_sideboard.html"), tmp_path / "sideboard.png", figure="refusal_replay.png")
    red, green, blue = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    highlighted = (red > 0.8) & (green < 0.2) & (blue < 0.2)  # nothing else in this scene (nor the captions) is red
    assert highlighted.sum() > 3000, f"{highlighted.sum()} red pixels"
    pin = (red > 0.8) & (green < 0.2) & (blue > 0.8)  # the magenta collision point
    assert pin.sum() > 20, "no collision point"


def test_sideboard_replay_page_says_the_failed_step_and_the_reason_in_words(demo_run):
    _, html = demo_run
    text = _overlay_text(html.with_name("replay_sideboard.html"))
    assert "DEFAULT: shared control stays off for the container" in text
    assert "A1: the hand's finger would hit the shelf's sideboard" in text


def test_mug_replay_page_says_the_mode_the_states_and_the_completion(demo_run):
    _, html = demo_run
    text = _overlay_text(html)
    for said in (
        "DEFAULT: you move the hand",
        "ACTIVE: mug task, state 'approach'",
        "ACTIVE: mug task, state 'lift'",
        "DEFAULT: the mug task was completed",
    ):
        assert said in text


def test_crossing_replay_page_says_the_pause_its_reason_and_the_completion(demo_run):
    _, html = demo_run
    text = _overlay_text(html.with_name("replay_crossing.html"))
    for said in ("PAUSED: mug task, state 'approach': the arm holds", "re-check failed: the hand", "DEFAULT: the mug task was completed"):
        assert said in text


def test_teleop_snapshot_mid_task_shows_the_refined_constraints(tmp_path):
    from meshcat_input import drive_teleop
    from pydrake.geometry import Meshcat, MeshcatParams

    from sct_drake.apps.teleop import make_teleop
    from sct_drake.scene.scenario import load_scenario

    session = make_teleop(load_scenario("mug_table"), Meshcat(MeshcatParams(port=0)))
    drive_teleop(session, "mug", lambda s: s["sct_state"] == "pre_grasp" and s["refinement_ready_s"] is not None)
    html = tmp_path / "teleop.html"
    html.write_text(session.static_html())
    pixels = _screenshot(html, tmp_path / "teleop.png", figure="teleop_mid_task.png")
    red, green, blue = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    constraints = (green - np.maximum(red, blue)) > 0.15  # the refined constraints: nothing else in the scene is green
    assert constraints.sum() > 300, f"{constraints.sum()} pixels of the refined constraints"
    assert "ACTIVE: mug task, state 'pre_grasp'" in _overlay_text(html)


def test_the_live_teleop_page_connects_through_the_gate_in_chromium(tmp_path):
    """A real browser opens the printed token URL: the page loads Drake's script through the gate,
    its websocket is accepted (the session starts, its first caption is logged), nothing is refused."""
    teleop = subprocess.Popen(
        [sys.executable, "-m", "sct_drake.cli", "teleop", "mug_table", "--duration", "60"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        url = None
        for line in teleop.stdout:
            if line.startswith("open http://127.0.0.1:"):
                url = line.split()[1]
                break
        assert url and "token=" in url
        if not CHROMIUM:
            _chromium(tmp_path, "--dump-dom")  # skips, or fails with CI set
        with tempfile.TemporaryDirectory() as profile:
            subprocess.run([CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--dump-dom", url], capture_output=True, text=True, timeout=120)
        teleop.send_signal(signal.SIGINT)
        out, _ = teleop.communicate(timeout=30)
    finally:
        if teleop.poll() is None:
            teleop.kill()
    assert "DEFAULT: you move the hand" in out, out[-2000:]
    summary = [line for line in out.splitlines() if line.startswith("teleop ended")]
    assert summary and "refused connections: none" in summary[-1], summary
