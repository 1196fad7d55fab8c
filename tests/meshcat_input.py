"""Drives a live page's input as a browser would: through a :class:`sct_drake.station.live.LiveGate`'s
``inject`` (the same checks as a browser's frame), or through Drake's testing hook
``Meshcat._InjectWebsocketMessage`` on a bare Meshcat (msgpack messages)."""

import msgpack as _msgpack


def msgpack(value) -> bytes:
    """The msgpack encoding of a message a Meshcat browser sends."""
    return _msgpack.packb(value)


def send(page, message: bytes) -> None:
    """``message`` as a browser frame to ``page`` (a LiveGate or a Meshcat)."""
    if hasattr(page, "inject"):
        page.inject(message)
    else:
        page._InjectWebsocketMessage(message)


def press_key(page, key: str) -> None:
    """The page's message for a key press: a click of the button bound to ``key`` (named
    ``joystick KEY`` by the keyboard source, or by its label in ``sct-drake teleop``)."""
    name = f"joystick {key}"
    if name not in page.GetButtonNames():
        from sct_drake.apps.teleop import KEY_LABELS

        name = KEY_LABELS.get(key, name)
    send(page, msgpack({"type": "button", "name": name}))


#: The keys that move the hand along +x, -x, +y, -y, +z, -z in the default mode.
AXIS_KEYS = (("KeyW", "KeyS"), ("KeyA", "KeyD"), ("KeyE", "KeyQ"))


def drive_teleop(session, task_id: str, until, *, time_limit: float = 40.0, step: float = 0.2) -> dict:
    """Drives a ``sct_drake.apps.teleop.TeleopSession`` with key presses as a person would: in the
    default mode the keys toward the task's closest entry pose (1 cm dead band), once active "W"
    (on to the next via point). Stops when ``until(status)`` holds (returns that status) or at
    ``time_limit`` of simulated time (raises AssertionError)."""
    handles = session.built.handles
    plant_context = handles.plant.GetMyContextFromRoot(session.context)
    while session.context.get_time() < time_limit:
        status = session.status()
        if until(status):
            return status
        if status["mode"] == "ACTIVE":
            press_key(session.page, "KeyW")
        elif not status["reason"]:
            X = handles.end_effector_frame.CalcPoseInWorld(plant_context)
            task = session.planner.tasks_at(handles.plant.GetPositions(plant_context))[task_id]
            error = task.tsr.poses(task.tsr.closest(X))[0].translation() - X.translation()
            for value, (plus, minus) in zip(error, AXIS_KEYS):
                if abs(value) > 0.01:
                    press_key(session.page, plus if value > 0 else minus)
        session.advance(step)
    raise AssertionError(f"not there after {time_limit} s: {session.status()}")


def set_gamepad(page, axes, buttons) -> None:
    gamepad = {"index": 0, "button_values": [float(b) for b in buttons], "axes": [float(a) for a in axes]}
    send(page, msgpack({"type": "gamepad", "name": "", "gamepad": gamepad}))


class ConnectedPage:
    """A websocket connection to a Meshcat server, as an open browser tab is (a minimal client:
    the HTTP upgrade handshake, then nothing). ``close()`` is the tab going away."""

    def __init__(self, meshcat, timeout: float = 5.0):
        import base64
        import os
        import socket
        import time

        self._meshcat = meshcat
        self._socket = socket.create_connection(("localhost", meshcat.port()), timeout=timeout)
        key = base64.b64encode(os.urandom(16)).decode()
        self._socket.sendall(
            (
                f"GET / HTTP/1.1\r\nHost: localhost:{meshcat.port()}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
            ).encode()
        )
        assert self._socket.recv(64).startswith(b"HTTP/1.1 101")
        self._wait(lambda: meshcat.GetNumActiveConnections() > 0, timeout, time)

    @staticmethod
    def _wait(condition, timeout, time) -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            assert time.monotonic() < deadline, "Meshcat did not see the connection change"
            time.sleep(0.01)

    def close(self, timeout: float = 5.0) -> None:
        import time

        self._socket.close()
        self._wait(lambda: self._meshcat.GetNumActiveConnections() == 0, timeout, time)
