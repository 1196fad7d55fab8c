"""Joystick recordings: ``t,axis0,axis1,axis2,mode,abort`` CSV files, read and written.

One header line, then one row per sample: ``t`` in seconds (finite, strictly increasing), three axes
in [-1, 1], two buttons (0 or 1). ``sct-drake simulate --joystick FILE.csv`` replays a file through
:class:`~sct_drake.systems.joystick_sources.ScriptedJoystickSource`; ``sct-drake teleop --record``
writes one with :class:`JoystickRecorder`. A malformed file is a :class:`RecordingError` at load
(:func:`check_recording_plays` once the duration is known); bad values are run-time faults.
What is refused where: docs/design-notes.md.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
from pydrake.systems.framework import Context, LeafSystem

from sct_drake.errors import SctDrakeError, read_text_file
from sct_drake.systems.joystick import NUM_BUTTONS

HEADER = ("t", "axis0", "axis1", "axis2", "mode", "abort")


class RecordingError(SctDrakeError):
    """A joystick recording cannot be read; the message names the file and the line."""


def load_recording(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(times (n,), axes (n, 3), buttons (n, 2))`` of a recording (see docs/design-notes.md)."""
    path = Path(path)
    text = read_text_file(path, what=f"joystick recording (a CSV with header {','.join(HEADER)})", error=RecordingError)
    rows = list(csv.reader(text.splitlines()))
    if not rows or tuple(field.strip() for field in rows[0]) != HEADER:
        raise RecordingError(f"{path}: line 1: the header must be {','.join(HEADER)}")
    values = []
    for number, row in enumerate(rows[1:], start=2):
        if not row or all(not field.strip() for field in row):
            continue  # blank lines
        if len(row) != len(HEADER):
            raise RecordingError(f"{path}: line {number}: {len(row)} fields, expected {len(HEADER)} ({','.join(HEADER)})")
        try:
            numbers = [float(field) for field in row]
        except ValueError:
            raise RecordingError(f"{path}: line {number}: a field is not a number: {','.join(row)}") from None
        if not math.isfinite(numbers[0]):
            raise RecordingError(f"{path}: line {number}: time {row[0]} is not finite")
        if values and numbers[0] <= values[-1][0]:
            raise RecordingError(f"{path}: line {number}: time {numbers[0]:g} s does not increase (previous row at {values[-1][0]:g} s)")
        values.append(numbers)
    if not values:
        raise RecordingError(f"{path}: no samples after the header")
    if values[-1][0] < 0.0:
        raise RecordingError(
            f"{path}: every sample is at a negative time (the last at {values[-1][0]:g} s); "
            f"a run starts at 0 s, so nothing of the recording would play"
        )
    array = np.array(values, dtype=float)
    return array[:, 0], array[:, 1:4], array[:, 4 : 4 + NUM_BUTTONS]


def check_recording_plays(path: str | Path, times: np.ndarray, duration: float, *, option: str = "--time-limit") -> None:
    """:class:`RecordingError` naming the file when every sample of a recording (its ``times``)
    comes at or after the end of a run of ``duration`` seconds (``option``: what sets the duration)."""
    if len(times) and float(times[0]) >= duration:
        raise RecordingError(
            f"{path}: the first sample is at {float(times[0]):g} s, not before the run ends "
            f"({option} {duration:g} s), so nothing of the recording would play"
        )


class JoystickRecorder(LeafSystem):
    """Writes the joystick source's ``axes`` and ``buttons`` to a recording every ``period``
    (a publish event; one row per sample, flushed as it goes, so an interrupted session keeps
    what it recorded). The file is created (with its header) when the system is built.

    .. pydrake_system::

        name: JoystickRecorder
        input_ports:
        - axes
        - buttons
    """

    def __init__(self, path: str | Path, *, period: float = 0.02):
        super().__init__()
        self.path = Path(path)
        try:
            self._file = self.path.open("w", newline="", buffering=1)
        except OSError as error:
            raise RecordingError(f"{self.path}: cannot write the joystick recording: {error.strerror or error}") from None
        self._writer = csv.writer(self._file)
        self._writer.writerow(HEADER)
        self._axes_port = self.DeclareVectorInputPort("axes", 3)
        self._buttons_port = self.DeclareVectorInputPort("buttons", NUM_BUTTONS)
        self.DeclarePeriodicPublishEvent(period, 0.0, self._write)

    def _write(self, context: Context) -> None:
        axes, buttons = self._axes_port.Eval(context), self._buttons_port.Eval(context)
        self._writer.writerow([f"{context.get_time():.4f}"] + [f"{v:.6g}" for v in axes] + [f"{v:.6g}" for v in buttons])

    def close(self) -> None:
        self._file.close()
