"""Every message on an LCM bus written to a log in LCM's own format (``lcm-logger``'s), stamped with
the simulated time; readable by ``lcm-logplayer``, ``lcm-spy`` and the ``lcm`` package's
``EventLog``."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import lcm
from pydrake.lcm import DrakeLcm


class LcmLogRecorder:
    """Subscribes to every channel of ``bus`` and writes each message it handles to ``path`` (an
    existing file is replaced), stamped ``clock()`` (s) in microseconds. :meth:`close` when done;
    ``count`` is the messages written per channel."""

    def __init__(self, bus: DrakeLcm, path: str | Path, clock: Callable[[], float]):
        self.path = Path(path)
        self._log = lcm.EventLog(str(self.path), "w", overwrite=True)
        self._clock = clock
        self.count: dict[str, int] = {}
        bus.SubscribeAllChannels(self._write)

    def _write(self, channel: str, data: bytes) -> None:
        if self._log is None:
            return
        self._log.write_event(int(round(self._clock() * 1e6)), channel, data)
        self.count[channel] = self.count.get(channel, 0) + 1

    def close(self) -> None:
        if self._log is not None:
            self._log.close()
            self._log = None


def read_log(path: str | Path) -> list[tuple[int, str, bytes]]:
    """``(utime, channel, data)`` of every event of an LCM log."""
    log = lcm.EventLog(str(path), "r")
    try:
        return [(event.timestamp, event.channel, event.data) for event in log]
    finally:
        log.close()
