"""The demo's HTML replays render offline in a real headless Chromium: the scene, not a blank page;
the refusal replay shows the bodies of the reason red, its REFUSED headline in its colour and the
reason in words; the suggestion replay at the offer shows the ghost and its arrow (the whole path
of each visible in the page's scene tree, cyan pixels on screen) and the refused bodies red; the
crossing replay at its pause shows PAUSED in its colour, one merged line for the pause and the
forearm red; a snapshot of teleop mid-task shows the refined constraints.

With ``SCT_DRAKE_UPDATE_FIGURES=1`` the screenshots are also written to ``diagrams/figures/``
(``refusal_replay.png``, ``suggestion_replay.png``, ``crossing_pause.png``, ``teleop_mid_task.png``).
"""

import html as html_lib
import json
import os
import re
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


def _chromium(html: Path, *arguments: str, fragment: str | None = None) -> subprocess.CompletedProcess:
    if not CHROMIUM:
        message = "Chromium is not installed: apt-get install chromium (.ci/run does; with CI set this fails)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run(
            [CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *arguments, html.as_uri() + (f"#{fragment}" if fragment else "")],
            capture_output=True,
            text=True,
            timeout=120,
        )


def _screenshot(html: Path, png: Path, *, figure: str | None = None, at_s: float | None = None) -> np.ndarray:
    """The page as Chromium shows it (``figure``: also kept as ``diagrams/figures/<figure>``
    with ``SCT_DRAKE_UPDATE_FIGURES`` set; ``at_s``: a replay opened paused at that time)."""
    import matplotlib.image

    _chromium(html, f"--screenshot={png}", fragment=f"t={at_s}" if at_s is not None else None)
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


#: What the page's scene tree has under a path at a replay time: every leaf below it with whether
#: it and each of its ancestors is visible (null until the replay is at that time).
_PROBE = """
(function () {
  const root = %(root)s, at = %(at)s;
  if (!(viewer.animator.duration > 0 && Math.abs(viewer.animator.time - at) < 1e-3)) { return null; }
  function leaves(node, chain, out, name) {
    const names = Object.keys(node.children);
    chain = chain.concat([node.object.visible]);
    if (!names.length) { out[name] = chain.every((v) => v) && node.object.children.every((c) => c.visible); }
    names.forEach((child) => leaves(node.children[child], chain, out, name + "/" + child));
  }
  let node = viewer.scene_tree, chain = [];
  for (const part of root) { chain.push(node.object.visible); node = node.children[part]; if (!node) { return {}; } }
  const out = {};
  leaves(node, chain, out, "");
  return JSON.stringify(out);
})()
"""


class _DevTools:
    """A headless Chromium showing ``url``, driven through its DevTools protocol (on loopback)."""

    def __init__(self, url: str, wait_s: float = 60.0):
        self.url, self.wait_s = url, wait_s

    def __enter__(self) -> "_DevTools":
        import time
        import urllib.request

        from websockets.sync.client import connect

        if not CHROMIUM:
            _chromium(Path(__file__), "--dump-dom")  # skips, or fails with CI set
        flags = [flag for flag in CHROMIUM_FLAGS if not flag.startswith("--timeout")]
        self._profile = tempfile.TemporaryDirectory()
        profile = self._profile.name
        arguments = [f"--user-data-dir={profile}", "--remote-debugging-port=0", "--remote-debugging-address=127.0.0.1", self.url]
        self._browser = subprocess.Popen([CHROMIUM, *flags, *arguments], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + self.wait_s
        active = Path(profile) / "DevToolsActivePort"
        while not active.is_file() or not active.read_text().strip():
            assert time.monotonic() < deadline and self._browser.poll() is None, "Chromium opened no DevTools port"
            time.sleep(0.2)
        port = active.read_text().split()[0]
        while not (pages := [t for t in json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json", timeout=10)) if t["type"] == "page"]):
            assert time.monotonic() < deadline, "no page in Chromium"
            time.sleep(0.2)
        self._connect = connect(pages[0]["webSocketDebuggerUrl"], max_size=None)
        self._socket = self._connect.__enter__()
        self._number = 0
        return self

    def call(self, method: str, **params) -> dict:
        self._number += 1
        self._socket.send(json.dumps({"id": self._number, "method": method, "params": params}))
        while (answer := json.loads(self._socket.recv(timeout=60))).get("id") != self._number:
            pass
        return answer.get("result", {})

    def evaluate(self, expression: str, wait_s: float | None = None):
        """The value of the JavaScript ``expression`` once it is not null (asserts it comes)."""
        import time

        deadline = time.monotonic() + (wait_s or self.wait_s)
        while (value := self.call("Runtime.evaluate", expression=expression, returnByValue=True).get("result", {}).get("value")) is None:
            assert time.monotonic() < deadline, f"no value of {expression[:200]}"
            time.sleep(0.5)
        return value

    def screenshot(self, png: Path, *, figure: str | None = None) -> np.ndarray:
        import base64

        import matplotlib.image

        png.write_bytes(base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"]))
        if figure and os.environ.get("SCT_DRAKE_UPDATE_FIGURES"):
            shutil.copyfile(png, FIGURES / figure)
        return matplotlib.image.imread(str(png))[:, :, :3]

    def __exit__(self, *exc) -> None:
        self._connect.__exit__(None, None, None)
        self._browser.terminate()
        self._browser.wait(timeout=30)
        self._profile.cleanup()


def _visible_leaves(html: Path, root: str, at_s: float) -> dict:
    """``{leaf: visible}`` under Meshcat path ``root`` of the replay ``html`` opened at ``at_s``:
    visible if the leaf and every group above it is, in the page's scene tree."""
    script = _PROBE % {"root": json.dumps([part for part in root.split("/") if part]), "at": json.dumps(at_s)}
    with _DevTools(f"{html.as_uri()}#t={at_s}") as page:
        leaves = json.loads(page.evaluate(script))
    return {leaf.removesuffix("/<object>"): shown for leaf, shown in leaves.items()}


def _entries(html: Path) -> list[dict]:
    """The captions of a replay, as its page holds them."""
    match = re.search(r'data-entries="([^"]*)"', html.read_text())
    return json.loads(html_lib.unescape(match.group(1)))


def _box(pixels: np.ndarray, hex_color: str, tolerance: float = 0.06) -> int:
    """How many pixels of the caption box (the top left of the page) have the colour ``#rrggbb``."""
    rgb = np.array([int(hex_color[k : k + 2], 16) / 255.0 for k in (1, 3, 5)])
    region = pixels[: pixels.shape[0] // 2, : pixels.shape[1] // 2]
    return int((np.abs(region - rgb).max(axis=-1) < tolerance).sum())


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
    mug = (red > 0.45) & (blue > 0.75) & (green < 0.45) & (blue - green > 0.35)  # the task's object: violet
    robot = (blue > 0.4) & (red < 0.35) & (blue - red > 0.2)  # the arm's blue joints
    wheels = (red < 0.08) & (green < 0.08) & (blue < 0.08)  # the black wheels
    assert mug.sum() > 50, "no mug pixels"
    assert robot.sum() > 500, "no robot pixels"
    assert wheels.sum() > 2000, "no wheelchair pixels"


def test_sideboard_replay_opens_paused_at_the_refusal_with_the_bodies_red_and_the_refused_headline_in_its_colour(demo_run, tmp_path):
    from sct_drake.station.replay import KIND_COLORS

    _, html = demo_run
    pixels = _screenshot(html.with_name("replay_sideboard.html"), tmp_path / "sideboard.png", figure="refusal_replay.png")
    red, green, blue = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    highlighted = (red > 0.8) & (green < 0.2) & (blue < 0.2)  # nothing else in this scene (nor the captions) is red
    assert highlighted.sum() > 3000, f"{highlighted.sum()} red pixels"
    pin = (red > 0.8) & (green < 0.2) & (blue > 0.8)  # the magenta collision point
    assert pin.sum() > 20, "no collision point"
    assert _box(pixels, KIND_COLORS["refused"]) > 1500, "no REFUSED badge in its colour"


def test_sideboard_replay_page_says_the_failed_step_and_the_reason_in_words(demo_run):
    _, html = demo_run
    text = _overlay_text(html.with_name("replay_sideboard.html"))
    assert "REFUSED: shared control stays off for the container" in text
    assert "A1: the hand's finger would hit the shelf's sideboard" in text
    assert "opened paused at" in text and "Open Controls (top right) > Animations" in text


def test_suggestion_replay_at_the_offer_shows_the_ghost_and_its_arrow_and_the_refused_bodies_red(demo_run, tmp_path):
    _, html = demo_run
    page = html.with_name("replay_suggestion.html")
    offer = next(entry["t"] for entry in _entries(page) if entry["kind"] == "guiding") + 0.3
    leaves = _visible_leaves(page, "drake/explanation/suggestion_0", offer)
    assert any(leaf.startswith("/ghost/") for leaf in leaves) and {"/arrow/shaft", "/arrow/head"} <= set(leaves), leaves
    assert all(leaves.values()), f"hidden at the offer: {[leaf for leaf, shown in leaves.items() if not shown]}"
    pixels = _screenshot(page, tmp_path / "suggestion.png", figure="suggestion_replay.png", at_s=offer)
    red, green, blue = (pixels[:, 530:, k] for k in range(3))  # right of the caption box (its blue ACTIVE badge)
    cyan = (blue > 0.6) & (green > 0.6) & (blue - red > 0.15) & (green - red > 0.1) & (abs(blue - green) < 0.2)  # the ghost, not the TSR's blue
    assert cyan.sum() > 3000, f"{cyan.sum()} cyan pixels"
    red, green, blue = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    assert ((red > 0.8) & (green < 0.2) & (blue < 0.2)).sum() > 2000, "the refused bodies are not red"


def test_crossing_replay_at_the_pause_shows_paused_in_its_colour_one_line_for_the_pause_and_the_forearm_red(demo_run, tmp_path):
    from sct_drake.station.replay import KIND_COLORS

    _, html = demo_run
    page = html.with_name("replay_crossing.html")
    paused = [entry["t"] for entry in _entries(page) if entry["kind"] == "paused"]
    assert len(paused) > 3  # the reason's distance changes at nearly every re-check
    pixels = _screenshot(page, tmp_path / "crossing.png", figure="crossing_pause.png", at_s=(paused[0] + paused[-1]) / 2)
    assert _box(pixels, KIND_COLORS["paused"]) > 1200, "no PAUSED badge in its colour"
    red, green, blue = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    assert ((red > 0.8) & (green < 0.2) & (blue < 0.2)).sum() > 2000, "the bodies of the failed re-check are not red"
    text = _overlay_text(page)
    merged = re.findall(r"\d+\.\d-\d+\.\d s PAUSED: \d+ re-checks failed, the forearm", text)
    assert len(merged) == 1 and text.count("PAUSED:") == 1, text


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
    assert "DEFAULT: the mug task was completed" in text and "re-checks failed, the forearm" in text
    paused = next(entry for entry in _entries(html.with_name("replay_crossing.html")) if entry["kind"] == "paused")
    assert paused["headline"] == "PAUSED: mug task, state 'approach': the arm holds" and paused["detail"].startswith("re-check failed: the hand")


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


_HEADLINE = "(document.querySelector('#sct-drake-explanation .headline') || {}).textContent || null"


def test_live_teleop_shows_its_caption_box_from_the_start_default_then_active_with_the_state(tmp_path):
    """The live page (through the gate) shows the session's caption box open over the scene: DEFAULT
    at first, and mid-task the ACTIVE badge in its colour with the SCT state (a screenshot's pixels)."""
    from meshcat_input import drive_teleop

    from sct_drake.apps.teleop import make_teleop, start_viewer
    from sct_drake.scene.scenario import load_scenario
    from sct_drake.station.live import LiveGate
    from sct_drake.station.replay import KIND_COLORS

    meshcat = start_viewer()
    with LiveGate(meshcat) as gate:
        session = make_teleop(load_scenario("mug_table"), meshcat, page=gate)
        with _DevTools(gate.web_url()) as page:
            first = page.evaluate(f"(t => t && t.startsWith('DEFAULT') ? t : null)({_HEADLINE})")
            assert first.startswith("DEFAULTyou move the hand")  # the badge, then the words
            drive_teleop(session, "mug", lambda s: s["sct_state"] == "pre_grasp")
            mid = page.evaluate(f"(t => t && t.includes('pre_grasp') ? t : null)({_HEADLINE})")
            assert mid == "ACTIVEmug task, state 'pre_grasp'"
            page.evaluate("new Promise(done => setTimeout(() => done(1), 1500))")  # the scene catches up
            pixels = page.screenshot(tmp_path / "live.png", figure="teleop_live.png")
            text = page.evaluate("document.getElementById('sct-drake-explanation').innerText")
    assert "keys: W/S forward/back" in text and "checking the mug task" in text  # the keys, and the timeline
    assert _box(pixels, KIND_COLORS["active"]) > 800, "no ACTIVE badge in its colour"
    panel = (np.abs(pixels[60:300, 20:480] - np.array([0.12, 0.13, 0.16])).max(axis=-1) < 0.08).mean()
    assert panel > 0.3, f"the caption box is not open over the scene ({panel:.0%} of its area)"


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
