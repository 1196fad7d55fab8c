"""The live session's gate: the one way from a browser into a running session (``sct-drake teleop``).

Drake's Meshcat has no access control and aborts on a message it cannot parse, so it listens on
127.0.0.1 only and a :class:`LiveGate` is what the user opens (``http://127.0.0.1:PORT/?token=TOKEN``):
a small HTTP and websocket server that serves Drake's page only with the session's token, accepts
websockets only with the token and the gate's own ``Origin``, relays what Drake sends, and decodes
what the browser sends itself (:mod:`sct_drake.station.live_input`), never passing it on.
Its rules and threads: docs/design-notes.md (and docs/safety.md).
"""

from __future__ import annotations

import asyncio
import hmac
import http
import ipaddress
import logging
import secrets
import threading
from collections import Counter
from urllib.parse import parse_qs, urlsplit

from websockets.asyncio.client import connect
from websockets.asyncio.server import serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Response

from sct_drake.errors import OptionError
from sct_drake.station.hosts import LOOPBACK, is_loopback, is_wildcard, open_warning, url_host
from sct_drake.station.live_input import (
    FRAME_OVERSIZED,
    FRAME_UNKNOWN_BUTTON,
    GATE_ERROR,
    MAX_FRAME_BYTES,
    UPSTREAM_UNAVAILABLE,
    Gamepad,
    decode_frame,
)
from sct_drake.station.live_page import CAPTIONS_PATH, PageOverlay

#: Largest websocket message the gate reads at all: beyond it the connection is closed (the page
#: reconnects) and counted as oversized.
MAX_MESSAGE_BYTES = 1024 * 1024
#: The paths of Drake's page (served only with the token).
PAGE_PATHS = ("/", "/index.html", "/meshcat.html")
#: How long the gate waits for Drake's Meshcat (s): an upstream connection, a file.
UPSTREAM_TIMEOUT_S = 10.0
#: How long a closing websocket waits for the other side's close (s) before dropping the socket.
CLOSE_TIMEOUT_S = 0.5
#: Largest file passed on from Drake's server (bytes).
MAX_UPSTREAM_BODY = 512 * 1024 * 1024

_WEBSOCKET_MESSAGE_TOO_BIG = 1009

_quiet = logging.getLogger("sct_drake.station.live.websockets")
_quiet.addHandler(logging.NullHandler())
_quiet.propagate = False  # the gate counts what goes wrong; the websockets library's own log would only repeat it


class LiveGate:
    """The gate in front of ``meshcat`` (docs/design-notes.md), listening on ``host:port`` (port 0: any
    free one) at once; :meth:`close` stops it. The input methods are the ones the joystick sources
    call on a Meshcat."""

    def __init__(
        self,
        meshcat,
        *,
        host: str = LOOPBACK,
        port: int = 0,
        token: str | None = None,
        max_frame_bytes: int = MAX_FRAME_BYTES,
        start_timeout_s: float = 10.0,
    ):
        self._meshcat = meshcat
        self._upstream_port = int(meshcat.port())
        self._host = host
        self._requested_port = int(port)
        self.token = token or secrets.token_urlsafe(24)
        self._max_frame = int(max_frame_bytes)
        self.overlay = PageOverlay()  # the session's caption box in the page, and its captions
        self._lock = threading.Lock()
        self._clicks: dict[str, int] = {}
        self._gamepad = Gamepad()
        self._gamepad_owner = None
        self._connections = 0
        self._faults: Counter = Counter()
        self._refused: Counter = Counter()
        self._addresses: list[tuple] = []
        self._port = 0
        self._origins: frozenset = frozenset()  # the gate's own origins, once its port is known
        self._loop = None
        self._stop = None
        self._closed = False
        self._error: BaseException | None = None
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, name="sct-live-gate", daemon=True)
        self._thread.start()
        if not self._ready.wait(start_timeout_s):
            raise RuntimeError(f"the live gate did not start within {start_timeout_s} s")
        if self._error is not None:
            raise self._error

    # -- what the session asks ------------------------------------------------------------------
    def web_url(self) -> str:
        """The address to open, token included."""
        return f"http://{url_host(self._host)}:{self._port}/?token={self.token}"

    def port(self) -> int:
        return self._port

    def addresses(self) -> list[tuple]:
        """The ``getsockname()`` of every socket the gate listens on."""
        return list(self._addresses)

    def alive(self) -> bool:
        """Whether the gate's thread still serves."""
        return self._thread.is_alive() and not self._closed

    def AddButton(self, name: str, keycode: str = "") -> None:
        """A control in the page (Drake's Meshcat shows it; ``keycode`` a key that clicks it) whose
        clicks the gate counts (from 0 again if it existed)."""
        self._meshcat.AddButton(name, keycode)
        with self._lock:
            self._clicks[name] = 0

    def DeleteButton(self, name: str, strict: bool = True) -> bool:
        with self._lock:
            known = self._clicks.pop(name, None) is not None
        if not known:
            if strict:
                raise RuntimeError(f"the live session has no button named '{name}'")
            return False
        self._meshcat.DeleteButton(name, strict=False)
        return True

    def GetButtonNames(self) -> list[str]:
        with self._lock:
            return list(self._clicks)

    def GetButtonClicks(self, name: str) -> int:
        with self._lock:
            if name not in self._clicks:
                raise RuntimeError(f"the live session has no button named '{name}'")
            return self._clicks[name]

    def GetGamepad(self) -> Gamepad:
        with self._lock:
            return self._gamepad

    def GetNumActiveConnections(self) -> int:
        """The browser connections that passed the token and Origin checks (0 once the gate stopped)."""
        if not self.alive():
            return 0
        with self._lock:
            return self._connections

    def faults(self) -> dict:
        """Dropped frames and handling errors so far: ``{kind: count}`` (:data:`~sct_drake.station.live_input.FAULT_KINDS`)."""
        with self._lock:
            return dict(sorted(self._faults.items()))

    def refused(self) -> dict:
        """Refused requests so far: ``{reason: count}`` (``no_token``, ``bad_token``, ``bad_origin``,
        ``page_without_token``)."""
        with self._lock:
            return dict(sorted(self._refused.items()))

    def inject(self, frame) -> None:
        """Takes ``frame`` (bytes; a str is a text frame) as a browser's: the same checks, the same counts."""
        self._accept(frame, owner="inject")

    def close(self, timeout_s: float = 2.0) -> None:
        """Closes every connection and stops listening (waits up to ``timeout_s``)."""
        if self._closed:
            return
        self._closed = True
        loop, stop = self._loop, self._stop
        if loop is not None and stop is not None:
            try:
                loop.call_soon_threadsafe(stop.set)
            except RuntimeError:  # the loop is already gone
                pass
        self._thread.join(timeout_s)

    def __enter__(self) -> "LiveGate":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- frames ---------------------------------------------------------------------------------
    def _count(self, kind: str) -> None:
        with self._lock:
            self._faults[kind] += 1

    def _accept(self, frame, owner) -> None:
        try:
            fault = self._apply(frame, owner)
        except Exception:  # noqa: BLE001 (nothing a frame does may end the gate)
            fault = GATE_ERROR
        if fault is not None:
            self._count(fault)

    def _apply(self, frame, owner) -> str | None:
        """The frame's effect (:func:`~sct_drake.station.live_input.decode_frame`); its fault kind if any."""
        event, fault = decode_frame(frame, self._max_frame)
        with self._lock:
            if event is not None and event[0] == "button":
                if event[1] not in self._clicks:
                    return FRAME_UNKNOWN_BUTTON
                self._clicks[event[1]] += 1
            elif event is not None:
                self._gamepad, self._gamepad_owner = event[1], owner
        return fault

    # -- the server (the gate's thread) ---------------------------------------------------------
    def _run(self) -> None:
        try:
            asyncio.run(self._serve())
        except BaseException as error:  # noqa: BLE001 (reported as no connection from now on)
            if not self._ready.is_set():
                self._error = error
                self._ready.set()
            else:
                self._count(GATE_ERROR)

    async def _serve(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        try:
            server = await serve(
                self._handle,
                self._host,
                self._requested_port,
                process_request=self._process_request,
                max_size=MAX_MESSAGE_BYTES,
                compression=None,
                server_header=None,
                logger=_quiet,
                close_timeout=CLOSE_TIMEOUT_S,
            )
        except OSError as error:
            self._error = OptionError(
                f"cannot listen on {self._host}:{self._requested_port} ({error.strerror or error}); choose another port, or 0 for any free port"
            )
            self._ready.set()
            return
        self._addresses = [sock.getsockname() for sock in server.sockets]
        self._port = self._addresses[0][1]
        self._origins = frozenset(f"http://{name}:{self._port}" for name in {LOOPBACK, "localhost", url_host(self._host)})
        self._ready.set()
        await self._stop.wait()
        server.close(close_connections=True)  # a closing handshake each, then the sockets dropped
        try:
            await asyncio.wait_for(server.wait_closed(), 2 * CLOSE_TIMEOUT_S)
        except asyncio.TimeoutError:  # a client that does not read: its socket is dropped
            for connection in list(server.connections):
                connection.transport.abort()

    def _refuse(self, connection, reason: str):
        with self._lock:
            self._refused[reason] += 1
        return connection.respond(http.HTTPStatus.FORBIDDEN, "Forbidden\n")

    def _token_ok(self, query: str) -> bool:
        values = parse_qs(query).get("token", [])
        return len(values) == 1 and hmac.compare_digest(values[0].encode(), self.token.encode())

    def _origin_ok(self, origin: str | None, host_header: str | None) -> bool:
        if origin is None:
            return False
        if origin in self._origins:
            return True
        if not is_wildcard(self._host) or not host_header or origin != f"http://{host_header}":
            return False
        name, _, port = host_header.rpartition(":")
        try:
            ipaddress.ip_address(name.strip("[]"))
        except ValueError:  # a name: it could resolve anywhere (DNS rebinding)
            return False
        return port == str(self._port)

    async def _process_request(self, connection, request):
        try:
            parts = urlsplit(request.path)
            upgrade = "websocket" in request.headers.get("Upgrade", "").lower()
            if upgrade:
                if "token=" not in parts.query:
                    return self._refuse(connection, "no_token")
                if not self._token_ok(parts.query):
                    return self._refuse(connection, "bad_token")
                if not self._origin_ok(request.headers.get("Origin"), request.headers.get("Host")):
                    return self._refuse(connection, "bad_origin")
                return None  # the websocket handshake goes on: _handle
            page = parts.path in PAGE_PATHS
            if (page or parts.path == CAPTIONS_PATH) and not self._token_ok(parts.query):
                return self._refuse(connection, "page_without_token")
            if parts.path == CAPTIONS_PATH:
                return self._captions(connection)
            return await self._proxy(connection, parts.path, page=page)
        except Exception:  # noqa: BLE001
            self._count(GATE_ERROR)
            return connection.respond(http.HTTPStatus.INTERNAL_SERVER_ERROR, "Internal error\n")

    def _captions(self, connection):
        body = self.overlay.payload()
        headers = Headers({"Content-Type": "application/json", "Content-Length": str(len(body)), "Cache-Control": "no-store"})
        headers["X-Content-Type-Options"] = "nosniff"
        return Response(200, "OK", headers, body)

    async def _proxy(self, connection, path: str, *, page: bool):
        """Drake's answer to ``GET path`` (no query: the token stays here)."""
        if not path.startswith("/") or len(path) > 2048 or not path.isascii() or not path.isprintable():
            return connection.respond(http.HTTPStatus.NOT_FOUND, "Not found\n")
        try:
            status, headers, body = await asyncio.wait_for(self._fetch(path), UPSTREAM_TIMEOUT_S)
        except Exception:  # noqa: BLE001
            self._count(UPSTREAM_UNAVAILABLE)
            return connection.respond(http.HTTPStatus.BAD_GATEWAY, "The viewer is not available\n")
        if page:  # Drake's page with the session's caption box
            body = self.overlay.inject(body)
        out = Headers()
        out["Content-Length"] = str(len(body))
        out["Cache-Control"] = "no-store" if page else headers.get("cache-control", "no-cache")
        if "content-type" in headers:  # Drake serves its scripts (cas-v1/...) without one: the browser sniffs them
            out["Content-Type"] = headers["content-type"]
            out["X-Content-Type-Options"] = "nosniff"
        out["X-Frame-Options"] = "DENY"
        out["Referrer-Policy"] = "no-referrer"
        out["Connection"] = "close"
        try:
            phrase = http.HTTPStatus(status).phrase
        except ValueError:
            phrase = "Unknown"
        return Response(status, phrase, out, body)

    async def _fetch(self, path: str) -> tuple[int, dict, bytes]:
        reader, writer = await asyncio.open_connection(LOOPBACK, self._upstream_port)
        try:
            writer.write(f"GET {path} HTTP/1.1\r\nHost: {LOOPBACK}:{self._upstream_port}\r\nConnection: close\r\n\r\n".encode("ascii"))
            await writer.drain()
            head = (await reader.readuntil(b"\r\n\r\n")).decode("latin-1").split("\r\n")
            status = int(head[0].split(" ", 2)[1])
            headers = {}
            for line in head[1:]:
                if ":" in line:
                    key, value = line.split(":", 1)
                    headers[key.strip().lower()] = value.strip()
            length = int(headers.get("content-length", "0"))
            if not 0 <= length <= MAX_UPSTREAM_BODY:
                raise ValueError(f"content length {length}")
            return status, headers, await reader.readexactly(length)
        finally:
            writer.close()

    async def _handle(self, browser) -> None:
        """One authenticated browser connection: Drake's messages down, the browser's frames to :meth:`_accept`."""
        try:
            upstream = await connect(
                f"ws://{LOOPBACK}:{self._upstream_port}/",
                max_size=None,
                compression=None,
                open_timeout=UPSTREAM_TIMEOUT_S,
                close_timeout=CLOSE_TIMEOUT_S,
                ping_interval=None,
                logger=_quiet,
            )
        except Exception:  # noqa: BLE001
            self._count(UPSTREAM_UNAVAILABLE)
            await browser.close(1011, "viewer unavailable")
            return
        with self._lock:
            self._connections += 1
        try:
            tasks = {asyncio.create_task(self._relay(upstream, browser)), asyncio.create_task(self._listen(browser))}
            done, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
            for task in pending:
                task.cancel()
            for task in done:
                if task.exception() is not None:
                    self._count(GATE_ERROR)
        except Exception:  # noqa: BLE001
            self._count(GATE_ERROR)
        finally:
            with self._lock:
                self._connections -= 1
                if self._gamepad_owner is browser:  # the page that drove the gamepad is gone: no gamepad
                    self._gamepad, self._gamepad_owner = Gamepad(), None
            for side in (upstream, browser):
                try:
                    await side.close()
                except Exception:  # noqa: BLE001
                    pass

    async def _relay(self, upstream, browser) -> None:
        try:
            async for message in upstream:
                await browser.send(message)
        except ConnectionClosed:
            pass

    async def _listen(self, browser) -> None:
        try:
            async for frame in browser:
                self._accept(frame, owner=browser)
        except ConnectionClosed as closed:
            if closed.sent is not None and closed.sent.code == _WEBSOCKET_MESSAGE_TOO_BIG:
                self._count(FRAME_OVERSIZED)


def open_view(meshcat, host: str, *, log) -> LiveGate:
    """A gate in front of ``meshcat`` on ``host`` (any free port) for watching only (no control is
    registered: a browser's clicks are dropped and counted); its address and, beyond this machine,
    the warning are logged."""
    gate = LiveGate(meshcat, host=host)
    if not is_loopback(host):
        log(open_warning(host, drives=False))
    log(f"live view: {gate.web_url()}")
    return gate
