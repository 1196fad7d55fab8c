"""What a browser may send a live session, as the gate (:mod:`sct_drake.station.live`) decodes it.

A frame is one websocket message, a binary msgpack map; two kinds are taken: ``{"type": "button",
"name": NAME}`` and ``{"type": "gamepad", "gamepad": {...}}`` (:func:`parse_gamepad`). Anything else
is dropped with its fault kind (:data:`FAULT_KINDS`); a bad gamepad frame reads as no gamepad.
The kinds: docs/design-notes.md. Pure Python and msgpack.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import msgpack

#: Largest frame decoded (bytes); a larger one is dropped and counted.
MAX_FRAME_BYTES = 64 * 1024
#: Most entries of a gamepad's ``button_values`` or ``axes`` (and most gamepads: its index is below).
MAX_GAMEPAD_VALUES = 64
#: Most characters of a button's name.
MAX_NAME_CHARS = 1024

FRAME_MALFORMED = "frame_malformed"
FRAME_TEXT = "frame_text"
FRAME_OVERSIZED = "frame_oversized"
FRAME_WRONG_TYPE = "frame_wrong_type"
FRAME_UNKNOWN_TYPE = "frame_unknown_type"
FRAME_UNKNOWN_BUTTON = "frame_unknown_button"
UPSTREAM_UNAVAILABLE = "upstream_unavailable"  # Drake's Meshcat did not take the connection or the request
GATE_ERROR = "gate_error"  # an exception in the gate's own handling (caught, counted, and the gate goes on)
FAULT_KINDS = (
    FRAME_MALFORMED,
    FRAME_TEXT,
    FRAME_OVERSIZED,
    FRAME_WRONG_TYPE,
    FRAME_UNKNOWN_TYPE,
    FRAME_UNKNOWN_BUTTON,
    UPSTREAM_UNAVAILABLE,
    GATE_ERROR,
)


@dataclass(frozen=True)
class Gamepad:
    """The browser's gamepad as last heard (``index`` None: no gamepad)."""

    index: int | None = None
    button_values: tuple = ()
    axes: tuple = ()


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _values(value, low: float, high: float) -> tuple | None:
    if not isinstance(value, list) or len(value) > MAX_GAMEPAD_VALUES:
        return None
    if not all(_number(v) and low <= v <= high for v in value):
        return None
    return tuple(float(v) for v in value)


def parse_gamepad(value) -> Gamepad | None:
    """The :class:`Gamepad` of a frame's ``gamepad`` field (``{}``: no gamepad), or None if it is
    not one: ``index`` an int in 0..63, ``button_values`` at most 64 finite numbers in [0, 1],
    ``axes`` at most 64 in [-1, 1]."""
    if not isinstance(value, dict):
        return None
    if not value:
        return Gamepad()
    index = value.get("index")
    if not (isinstance(index, int) and not isinstance(index, bool) and 0 <= index < MAX_GAMEPAD_VALUES):
        return None
    buttons, axes = _values(value.get("button_values"), 0.0, 1.0), _values(value.get("axes"), -1.0, 1.0)
    if buttons is None or axes is None:
        return None
    return Gamepad(index, buttons, axes)


def decode_frame(frame, max_bytes: int = MAX_FRAME_BYTES) -> tuple[tuple | None, str | None]:
    """``(event, fault)`` of one frame: ``event`` ``("button", name)``, ``("gamepad", Gamepad)`` or
    None (dropped); ``fault`` the kind it is counted as, or None. A wrong gamepad frame gives
    ``("gamepad", Gamepad())`` (no gamepad) with its fault."""
    if isinstance(frame, str):
        return None, FRAME_TEXT
    if not isinstance(frame, (bytes, bytearray, memoryview)):
        return None, FRAME_WRONG_TYPE
    if len(frame) > max_bytes:
        return None, FRAME_OVERSIZED
    try:
        message = msgpack.unpackb(frame, raw=False, strict_map_key=True)
    except Exception:  # noqa: BLE001 (FormatError, ExtraData, StackError, ValueError, ...)
        return None, FRAME_MALFORMED
    if not isinstance(message, dict) or not isinstance(message.get("type"), str):
        return None, FRAME_WRONG_TYPE
    if message["type"] == "button":
        name = message.get("name")
        if not isinstance(name, str) or len(name) > MAX_NAME_CHARS:
            return None, FRAME_WRONG_TYPE
        return ("button", name), None
    if message["type"] == "gamepad":
        gamepad = parse_gamepad(message.get("gamepad"))
        return ("gamepad", gamepad or Gamepad()), None if gamepad is not None else FRAME_WRONG_TYPE
    return None, FRAME_UNKNOWN_TYPE
