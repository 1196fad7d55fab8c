"""The live session's gate (``sct_drake.station.live``): only the page with the session's token and the
gate's own Origin drives the arm, Drake's Meshcat never sees a browser frame, a bad frame is
dropped and counted while the session goes on, and ``sct-drake teleop`` listens on 127.0.0.1 only
and ends on SIGINT/SIGTERM with a summary line.

A real teleop session (``TeleopSession`` headless, its input through a ``LiveGate``) and a raw
websocket client (the ``websockets`` sync client) on loopback.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect

from sct_drake.apps.teleop import KEY_LABELS, make_teleop, start_viewer
from sct_drake.scene.scenario import load_scenario
from sct_drake.station import visualization
from sct_drake.station.hosts import host_address, open_warning
from sct_drake.station.live import MAX_MESSAGE_BYTES, LiveGate
from sct_drake.station.live_input import (
    FRAME_MALFORMED,
    FRAME_OVERSIZED,
    FRAME_TEXT,
    FRAME_UNKNOWN_BUTTON,
    FRAME_UNKNOWN_TYPE,
    FRAME_WRONG_TYPE,
    MAX_FRAME_BYTES,
    parse_gamepad,
)


# -- helpers ------------------------------------------------------------------------------------
def _wait(condition, timeout: float = 10.0, what: str = "the condition") -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.01)


def _ws_url(gate: LiveGate, *, token: str | None = "right") -> str:
    base = f"ws://127.0.0.1:{gate.port()}/"
    if token is None:
        return base
    return base + f"?token={gate.token if token == 'right' else token}"


def _origin(gate: LiveGate) -> str:
    return f"http://127.0.0.1:{gate.port()}"


@contextlib.contextmanager
def _page(gate: LiveGate, *, url: str | None = None, origin: str | None = "own"):
    """A websocket client as the page is: the token in the URL and the gate's Origin (by default)."""
    with connect(url or _ws_url(gate), origin=_origin(gate) if origin == "own" else origin, open_timeout=10, max_queue=None, max_size=None) as ws:
        _wait(lambda: gate.GetNumActiveConnections() > 0, what="the gate to count the connection")
        yield ws


def _refused(gate: LiveGate, **kwargs) -> int:
    """The HTTP status of a refused upgrade (fails if it was accepted)."""
    with pytest.raises(InvalidStatus) as refusal:
        with _page(gate, **kwargs):
            pass
    return refusal.value.response.status_code


def _button(name: str) -> bytes:
    return msgpack.packb({"type": "button", "name": name})


def _gamepad(axes, buttons=(0.0, 0.0, 0.0)) -> bytes:
    return msgpack.packb({"type": "gamepad", "name": "", "gamepad": {"index": 0, "button_values": list(buttons), "axes": list(axes)}})


def _listening_addresses(port: int) -> set[str]:
    """The local addresses of the TCP sockets listening on ``port`` (``/proc/net/tcp``, ``tcp6``)."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            address, hex_port = fields[1].split(":")
            if fields[3] == "0A" and int(hex_port, 16) == port:  # 0A: LISTEN
                raw = bytes.fromhex(address)
                if len(raw) == 4:
                    found.add(".".join(str(b) for b in raw[::-1]))
                else:
                    words = [raw[i : i + 4][::-1] for i in range(0, 16, 4)]
                    import ipaddress

                    found.add(str(ipaddress.IPv6Address(b"".join(words))))
    return found


def _process_listening_ports(pid: int) -> set[int]:
    """The TCP ports process ``pid`` listens on (its socket inodes in ``/proc/net/tcp``)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        with contextlib.suppress(OSError):
            target = os.readlink(fd)
            if target.startswith("socket:["):
                inodes.add(target[8:-1])
    ports = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A" and fields[9] in inodes:
                ports.add(int(fields[1].split(":")[1], 16))
    return ports


class _Viewer:
    """What the gate needs of a Meshcat when no browser connects: a port and AddButton."""

    def port(self):
        return 9

    def AddButton(self, name, keycode=""):
        pass


class Session:
    """A headless teleop session (mug_table, backed out: default mode, nothing checked) whose input
    is a LiveGate in front of its Meshcat."""

    def __init__(self):
        self.meshcat = start_viewer()
        self.gate = LiveGate(self.meshcat)
        self.teleop = make_teleop(load_scenario("mug_table"), self.meshcat, page=self.gate)
        handles = self.teleop.built.handles
        self._frame = handles.end_effector_frame
        self._plant_context = handles.plant.GetMyContextFromRoot(self.teleop.context)
        self.teleop.advance(0.3)

    def hand(self) -> np.ndarray:
        return self._frame.CalcPoseInWorld(self._plant_context).translation().copy()

    def command(self) -> np.ndarray:
        """The commanded hand position (the state machine's output)."""
        return self.teleop.diagram.GetOutputPort("commanded_pose").Eval(self.teleop.context).translation().copy()

    def press(self, ws, key: str, times: int = 8) -> None:
        """``key`` pressed ``times`` over the websocket, the simulation advancing 0.25 s after each."""
        name = KEY_LABELS[key]
        for _ in range(times):
            clicks = self.gate.GetButtonClicks(name)
            ws.send(_button(name))
            _wait(lambda name=name, clicks=clicks: self.gate.GetButtonClicks(name) > clicks, what="the gate to count the click")
            self.teleop.advance(0.25)

    def close(self) -> None:
        self.teleop.close()
        self.gate.close()


@pytest.fixture
def session():
    session = Session()
    yield session
    session.close()


def _moved(session: Session, start: np.ndarray) -> float:
    session.teleop.advance(1.0)
    return float(np.linalg.norm(session.hand() - start))


# -- where it listens ------------------------------------------------------------------------------
def test_the_gate_and_drakes_meshcat_listen_on_127_0_0_1_only(session):
    assert [address[0] for address in session.gate.addresses()] == ["127.0.0.1"]
    assert _listening_addresses(session.gate.port()) == {"127.0.0.1"}
    assert _listening_addresses(session.meshcat.port()) == {"127.0.0.1"}
    assert session.gate.web_url() == f"http://127.0.0.1:{session.gate.port()}/?token={session.gate.token}"
    assert len(session.gate.token) >= 32


def test_start_meshcat_listens_on_127_0_0_1_by_default():
    meshcat = visualization.start_meshcat()
    assert _listening_addresses(meshcat.port()) == {"127.0.0.1"}


def test_the_host_option_takes_ip_addresses_and_warns_when_the_page_is_opened_wider():
    import argparse

    assert host_address("0.0.0.0") == "0.0.0.0" and host_address("localhost") == "127.0.0.1" and host_address("::1") == "::1"
    with pytest.raises(argparse.ArgumentTypeError, match="is not an IP address"):
        host_address("example.org")
    assert "anyone who can reach it can see the scene" in open_warning("0.0.0.0", drives=True)
    assert "still needs the token" in open_warning("192.168.1.5", drives=True)
    assert "token" not in open_warning("192.168.1.5", drives=False)


# -- who may connect -----------------------------------------------------------------------------------
def test_the_page_is_served_only_with_the_token(session):
    gate = session.gate
    with urllib.request.urlopen(gate.web_url(), timeout=10) as response:
        page = response.read().decode()
        assert response.status == 200 and "meshcat" in page.lower()
        assert response.headers["Cache-Control"] == "no-store"
    script = re.search(r'<script type="text/javascript" src="([^"]+)"', page).group(1)
    with urllib.request.urlopen(f"http://127.0.0.1:{gate.port()}/{script}", timeout=10) as response:
        assert response.status == 200 and len(response.read()) > 100_000  # meshcat.js, passed on from Drake's server
        # Drake sends its script with no type: "nosniff" would make a browser refuse to run it.
        assert response.headers.get("Content-Type", "").endswith("javascript") or response.headers.get("X-Content-Type-Options") is None
    for url in (f"http://127.0.0.1:{gate.port()}/", f"http://127.0.0.1:{gate.port()}/?token=wrong"):
        with pytest.raises(urllib.error.HTTPError) as refusal:
            urllib.request.urlopen(url, timeout=10)
        assert refusal.value.code == 403
    assert gate.refused() == {"page_without_token": 2}


def test_the_page_carries_the_sessions_caption_box_and_its_captions_come_with_the_token_only(session):
    from sct_drake.station.live_page import CAPTIONS_PATH
    from sct_drake.station.replay import OVERLAY_ID

    gate = session.gate
    with urllib.request.urlopen(gate.web_url(), timeout=10) as response:
        page = response.read().decode()
    assert page.index(f'id="{OVERLAY_ID}"') < page.rindex("</body>") and f'data-live="{CAPTIONS_PATH}"' in page
    assert "keys: W/S forward/back" in page  # the keys in the box, not in Meshcat's collapsed panel
    with urllib.request.urlopen(f"http://127.0.0.1:{gate.port()}{CAPTIONS_PATH}?token={gate.token}", timeout=10) as response:
        captions = json.loads(response.read())
        assert response.headers["Content-Type"] == "application/json"
    assert captions["entries"][-1]["headline"].startswith("DEFAULT: you move the hand") and captions["rows"]
    with pytest.raises(urllib.error.HTTPError) as refusal:
        urllib.request.urlopen(f"http://127.0.0.1:{gate.port()}{CAPTIONS_PATH}", timeout=10)
    assert refusal.value.code == 403


def test_a_websocket_without_the_token_is_refused_and_moves_nothing(session):
    gate = session.gate
    start = session.hand()
    assert _refused(gate, url=_ws_url(gate, token=None)) == 403
    assert _refused(gate, url=_ws_url(gate, token="not-the-token")) == 403
    assert _refused(gate, url=_ws_url(gate, token=gate.token[:-1])) == 403
    assert gate.GetNumActiveConnections() == 0
    assert gate.refused() == {"no_token": 1, "bad_token": 2} and gate.faults() == {}
    assert _moved(session, start) < 0.005
    assert session.teleop.status()["mode"] == "DEFAULT"


def test_a_websocket_with_the_token_but_a_foreign_origin_is_refused_and_moves_nothing(session):
    gate = session.gate
    start = session.hand()
    for origin in ("http://evil.example", f"http://127.0.0.1:{gate.port() + 1}", f"https://127.0.0.1:{gate.port()}", "null", None):
        assert _refused(gate, origin=origin) == 403
    assert gate.GetNumActiveConnections() == 0
    assert gate.refused() == {"bad_origin": 5}
    assert _moved(session, start) < 0.005


@pytest.mark.slow
def test_with_the_token_and_its_origin_a_key_press_moves_the_hand(session):
    start = session.hand()
    with _page(session.gate) as ws:
        session.press(ws, "KeyS")  # S: back, -x
        session.teleop.advance(1.0)
        moved = session.hand() - start
    assert moved[0] < -0.08, moved
    assert session.gate.faults() == {}


@pytest.mark.slow
def test_the_page_on_localhost_is_its_own_origin_too(session):
    start = session.hand()
    with _page(
        session.gate, url=f"ws://localhost:{session.gate.port()}/?token={session.gate.token}", origin=f"http://localhost:{session.gate.port()}"
    ) as ws:
        session.press(ws, "KeyA", times=6)  # A: left, +y
        session.teleop.advance(1.0)
    assert (session.hand() - start)[1] > 0.05


@pytest.mark.slow
def test_a_gamepad_frame_with_the_token_drives_the_arm_and_the_arm_holds_when_the_page_goes_away(session):
    start = session.hand()
    with _page(session.gate) as ws:
        ws.send(_gamepad([0.0, 1.0, 0.0, 0.0]))  # left stick pulled: joystick axis 1 at -1, to the right (-y)
        _wait(lambda: session.gate.GetGamepad().index == 0, what="the gamepad")
        session.teleop.advance(1.5)
        moved = session.hand() - start
        assert moved[1] < -0.05, moved
    _wait(lambda: session.gate.GetNumActiveConnections() == 0, what="the gate to see the page go")
    assert session.gate.GetGamepad().index is None  # the page that drove it is gone: no gamepad
    session.teleop.advance(0.1)
    held = session.command()
    session.teleop.advance(1.5)
    np.testing.assert_allclose(session.command(), held, atol=1e-9)  # the arm holds where it was commanded
    held = session.hand()
    with _page(session.gate) as ws:  # the page comes back: accepted again
        session.press(ws, "KeyE", times=6)  # E: up, +z
        session.teleop.advance(1.0)
    assert (session.hand() - held)[2] > 0.05


def test_browser_frames_never_reach_drakes_meshcat(session):
    name = KEY_LABELS["KeyW"]
    with _page(session.gate) as ws:
        ws.send(_button(name))
        _wait(lambda: session.gate.GetButtonClicks(name) == 1, what="the click")
    assert session.meshcat.GetButtonClicks(name) == 0
    assert name in session.meshcat.GetButtonNames()  # the control is shown in the page


@pytest.mark.slow
def test_a_stopped_gate_reads_as_no_connection_and_the_arm_holds(session):
    with _page(session.gate) as ws:
        ws.send(_gamepad([0.0, 1.0, 0.0, 0.0]))
        _wait(lambda: session.gate.GetGamepad().index == 0, what="the gamepad")
        session.gate.close()
        assert session.gate.GetNumActiveConnections() == 0
    session.teleop.advance(0.1)
    held = session.command()
    session.teleop.advance(1.5)
    np.testing.assert_allclose(session.command(), held, atol=1e-9)


# -- bad frames: dropped, counted, the loop goes on -----------------------------------------------------
BAD_FRAMES = {
    "not-msgpack": (b"\xc1\xff\x00 not msgpack", FRAME_MALFORMED),
    "truncated-msgpack": (msgpack.packb({"type": "button", "name": "x"})[:-2], FRAME_MALFORMED),
    "two-values": (msgpack.packb({"type": "button"}) + b"\x01", FRAME_MALFORMED),
    "nested-too-deep": (b"\x91" * 5000 + b"\x00", FRAME_MALFORMED),
    "gamepad-without-gamepad": (msgpack.packb({"type": "gamepad", "name": ""}), FRAME_WRONG_TYPE),
    "gamepad-axes-strings": (msgpack.packb({"type": "gamepad", "gamepad": {"index": 0, "button_values": [], "axes": ["1"]}}), FRAME_WRONG_TYPE),
    "gamepad-axis-nan": (_gamepad([math.nan, 0.0, 0.0, 0.0]), FRAME_WRONG_TYPE),
    "gamepad-axis-out-of-range": (_gamepad([0.0, 5.0, 0.0, 0.0]), FRAME_WRONG_TYPE),
    "gamepad-index-bool": (msgpack.packb({"type": "gamepad", "gamepad": {"index": True, "button_values": [], "axes": []}}), FRAME_WRONG_TYPE),
    "gamepad-too-many-axes": (_gamepad([0.0] * 1000), FRAME_WRONG_TYPE),
    "button-name-int": (msgpack.packb({"type": "button", "name": 7}), FRAME_WRONG_TYPE),
    "not-a-map": (msgpack.packb([1, 2, 3]), FRAME_WRONG_TYPE),
    "type-not-a-string": (msgpack.packb({"type": 1}), FRAME_WRONG_TYPE),
    "unknown-type": (msgpack.packb({"type": "slider", "name": "x", "value": 1.0}), FRAME_UNKNOWN_TYPE),
    "unknown-button": (_button("rm -rf"), FRAME_UNKNOWN_BUTTON),
    "oversized": (msgpack.packb({"type": "button", "name": "x" * (MAX_FRAME_BYTES + 10)}), FRAME_OVERSIZED),
    "text-frame": ('{"type": "button", "name": "W: forward +x (rotate: roll +)"}', FRAME_TEXT),
}


@pytest.mark.parametrize("name", list(BAD_FRAMES))
def test_a_bad_frame_is_counted_by_kind_and_changes_nothing(name):
    frame, kind = BAD_FRAMES[name]
    with LiveGate(_Viewer()) as gate:
        gate.AddButton("go")
        gate.inject(_gamepad([0.5, 0.0, 0.0, 0.0]))
        gate.inject(frame)
        assert gate.faults() == {kind: 1}
        assert gate.GetButtonClicks("go") == 0
        if name.startswith("gamepad"):  # a broken gamepad frame is no command: no gamepad until a good one
            assert gate.GetGamepad().index is None
        else:
            assert gate.GetGamepad().axes[0] == 0.5


_json = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**63), 2**64 - 1) | st.floats() | st.text(max_size=8) | st.binary(max_size=8),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4),
    max_leaves=12,
)


@given(
    st.one_of(
        st.binary(max_size=256),
        st.text(max_size=64),
        _json.map(msgpack.packb),
        st.dictionaries(st.sampled_from(["type", "name", "gamepad"]), _json, max_size=3).map(msgpack.packb),
        st.fixed_dictionaries({"type": st.just("gamepad"), "gamepad": _json}).map(msgpack.packb),
    )
)
@pytest.mark.slow
@settings(max_examples=300, deadline=None)
def test_any_frame_is_taken_or_counted_and_never_raises(frame):
    with LiveGate(_Viewer()) as gate:
        gate.AddButton("go")
        gate.inject(frame)
        faults = gate.faults()
        assert sum(faults.values()) <= 1 and "gate_error" not in faults
        assert gate.GetButtonClicks("go") <= 1
        pad = gate.GetGamepad()
        assert pad.index is None or all(math.isfinite(v) and -1 <= v <= 1 for v in pad.axes)


@pytest.mark.slow
def test_garbage_on_the_gate_port_is_dropped_and_the_page_still_connects(session):
    import socket

    for garbage in (b"\x00\xff" * 500, b"GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n\r\n", b"POST / HTTP/1.1\r\n\r\nbody"):
        with socket.create_connection(("127.0.0.1", session.gate.port()), timeout=5) as raw:
            raw.sendall(garbage)
            raw.shutdown(socket.SHUT_WR)
            with contextlib.suppress(OSError):
                raw.recv(4096)
    start = session.hand()
    with _page(session.gate) as ws:
        session.press(ws, "KeyS", times=6)
    assert _moved(session, start) > 0.05 and session.gate.alive()


def test_parse_gamepad_takes_what_the_page_sends_and_nothing_else():
    assert parse_gamepad({}).index is None
    pad = parse_gamepad({"index": 1, "button_values": [0, 1, 0.5], "axes": [-1, 0.25, 1, 0]})
    assert pad.index == 1 and pad.button_values == (0.0, 1.0, 0.5) and pad.axes == (-1.0, 0.25, 1.0, 0.0)
    for bad in (
        None,
        [],
        {"index": 0},
        {"index": -1, "button_values": [], "axes": []},
        {"index": 0, "button_values": [2], "axes": []},
        {"index": 0, "button_values": [], "axes": [math.inf]},
        {"index": 0.0, "button_values": [], "axes": []},
    ):
        assert parse_gamepad(bad) is None


@pytest.mark.slow
def test_malformed_frames_over_the_websocket_are_counted_and_the_session_goes_on(session):
    gate = session.gate
    with _page(gate) as ws:
        for frame, _ in BAD_FRAMES.values():
            ws.send(frame)
        _wait(lambda: sum(gate.faults().values()) == len(BAD_FRAMES), what="every bad frame counted")
        expected = {}
        for _, kind in BAD_FRAMES.values():
            expected[kind] = expected.get(kind, 0) + 1
        assert gate.faults() == expected
        t = session.teleop.context.get_time()
        start = session.hand()
        session.press(ws, "KeyS", times=6)  # the same connection still drives the arm
        session.teleop.advance(1.0)
        assert session.teleop.context.get_time() > t + 2.0
        assert (session.hand() - start)[0] < -0.05
    assert session.teleop.summary(1.0, ended="test")["faults"] == expected


@pytest.mark.slow
def test_a_message_over_the_protocol_limit_closes_that_connection_counted_and_the_page_can_reconnect(session):
    gate = session.gate
    with _page(gate) as ws:
        ws.send(b"\x00" * (MAX_MESSAGE_BYTES + 1))
        with pytest.raises(ConnectionClosed):
            for _ in range(1000):
                ws.recv(timeout=10)
    _wait(lambda: gate.faults().get(FRAME_OVERSIZED) == 1, what="the oversized message counted")
    start = session.hand()
    with _page(gate) as ws:
        session.press(ws, "KeyS", times=6)
    assert _moved(session, start) > 0.05


# -- run_teleop and the teleop process ---------------------------------------------------------------
def test_run_teleop_holds_while_the_page_is_gone_takes_it_back_and_ends_when_asked():
    from sct_drake.apps.teleop import run_teleop

    lines, result, stop = [], {}, threading.Event()
    thread = threading.Thread(target=lambda: result.update(run_teleop(load_scenario("mug_table"), stop=stop, log=lines.append)), daemon=True)
    thread.start()
    _wait(lambda: any(line.startswith("open http://127.0.0.1:") for line in lines), timeout=60, what="the URL")
    url = next(line.split()[1] for line in lines if line.startswith("open "))
    with _teleop_page(url):
        _wait(lambda: any(line.startswith("DEFAULT") for line in lines), timeout=30, what="the session to run")
    _wait(lambda: "the browser page is gone: the arm holds until it is back" in lines, what="the page to be seen gone")
    with _teleop_page(url):
        _wait(lambda: "the browser page is back" in lines, what="the page to be seen back")
    stop.set()
    thread.join(10)
    assert not thread.is_alive()
    assert result["ended"] == "stopped" and result["sim_s"] > 0 and result["faults"] == {}
    assert lines[-1].startswith("teleop ended (stopped)")


def _start_teleop(*arguments: str) -> tuple[subprocess.Popen, str, list[str]]:
    """``sct-drake teleop mug_table`` in a subprocess, its URL, and its output so far (read on in a thread)."""
    process = subprocess.Popen(
        [sys.executable, "-m", "sct_drake.cli", "teleop", "mug_table", "--port", "0", *arguments],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    lines: list[str] = []
    url = None
    deadline = time.monotonic() + 120
    while url is None and time.monotonic() < deadline:
        line = process.stdout.readline()
        if not line:
            break
        lines.append(line)
        match = re.search(r"open (http://\S+) in a browser", line)
        url = match.group(1) if match else None
    assert url, "teleop printed no URL:\n" + "".join(lines)
    threading.Thread(target=lambda: lines.extend(iter(process.stdout.readline, "")), daemon=True).start()
    return process, url, lines


@contextlib.contextmanager
def _teleop_page(url: str):
    port = int(re.search(r":(\d+)/", url).group(1))
    with connect(url.replace("http://", "ws://", 1), origin=f"http://127.0.0.1:{port}", open_timeout=10, max_queue=None, max_size=None) as ws:
        yield ws


@pytest.mark.slow
@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM], ids=lambda number: number.name)
def test_a_signal_ends_teleop_with_a_summary_line_and_exit_0(stop):
    process, url, lines = _start_teleop("--duration", "3600")
    try:
        with _teleop_page(url) as ws:
            ws.send(b"\xc1 not msgpack")
            ws.send(msgpack.packb({"type": "gamepad", "name": ""}))
            time.sleep(1.5)  # the session runs
            assert process.poll() is None
            sent = time.monotonic()
            process.send_signal(stop)
            status = process.wait(timeout=10)
            elapsed = time.monotonic() - sent
    finally:
        if process.poll() is None:
            process.kill()
    time.sleep(0.1)
    summary = [line for line in lines if line.startswith("teleop ended")]
    assert status == 0 and elapsed < 10
    assert len(summary) == 1 and f"({stop.name})" in summary[0], "".join(lines)
    assert "frame_malformed 1" in summary[0] and "frame_wrong_type 1" in summary[0]
    assert re.search(r"\d+ tasks? completed, \d+ activations", summary[0])


@pytest.mark.slow
def test_teleop_listens_on_127_0_0_1_only_and_ends_at_its_duration_with_a_summary():
    process, url, lines = _start_teleop("--duration", "4")
    try:
        assert url.startswith("http://127.0.0.1:") and "?token=" in url
        ports = _process_listening_ports(process.pid)
        assert len(ports) == 2  # the gate, and Drake's Meshcat behind it
        for port in ports:
            assert _listening_addresses(port) == {"127.0.0.1"}
        assert process.wait(timeout=60) == 0
    finally:
        if process.poll() is None:
            process.kill()
    time.sleep(0.1)
    assert any(line.startswith("teleop ended (duration reached)") for line in lines), "".join(lines)


@pytest.mark.slow
def test_teleop_record_refuses_an_existing_file_unless_overwrite(tmp_path):
    existing = tmp_path / "earlier.csv"
    existing.write_text("t,axis0,axis1,axis2,mode,abort\n0,0,0,0,0,0\n")
    run = subprocess.run(
        [sys.executable, "-m", "sct_drake.cli", "teleop", "mug_table", "--record", str(existing)], capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 2
    assert run.stderr.strip().count("\n") == 0 and str(existing) in run.stderr and "--overwrite" in run.stderr
    assert existing.read_text() == "t,axis0,axis1,axis2,mode,abort\n0,0,0,0,0,0\n"
    run = subprocess.run(
        [sys.executable, "-m", "sct_drake.cli", "teleop", "mug_table", "--record", str(existing), "--overwrite", "--duration", "1"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    assert "teleop ended (duration reached)" in run.stdout
    assert existing.read_text().startswith("t,axis0,axis1,axis2,mode,abort")


def test_teleop_help_lists_the_keys():
    run = subprocess.run([sys.executable, "-m", "sct_drake.cli", "teleop", "--help"], capture_output=True, text=True, timeout=60)
    text = " ".join(run.stdout.split())
    assert run.returncode == 0
    for words in (
        "W / S forward +x / back -x",
        "A / D left +y / right -y",
        "E / Q up +z / down -z",
        "M switch move / rotate",
        "X abort the active task",
        "G after a refusal: guide the hand",
        "buttons 0 = M, 1 = X, 2 = G",
        "--host ADDRESS",
        "--overwrite",
    ):
        assert words in text, words
    assert "\n  W / S " in run.stdout  # a table, one key a line
