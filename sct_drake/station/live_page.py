"""What the live page shows beyond Drake's scene: the session's caption box, open from the start.

Drake's live page has no place for text but its controls panel (collapsed). The gate
(:mod:`sct_drake.station.live`) puts a :class:`PageOverlay` into the page it serves: the caption box of
:mod:`sct_drake.station.replay` (mode, SCT state, headline, reason, keys) before ``</body>``, whose
script fetches the session's captions from :data:`CAPTIONS_PATH` (with the page's token) a few
times a second. The session publishes them (:meth:`PageOverlay.publish`); nothing waits for the
browser. Pure Python.
"""

from __future__ import annotations

import json
import threading

#: Where the page fetches the captions (served by the gate with the session's token only).
CAPTIONS_PATH = "/sct-drake/captions.json"


class PageOverlay:
    """The overlay's HTML and the captions it fetches, shared between the session's thread
    (:meth:`set_html`, :meth:`publish`) and the gate's (:meth:`inject`, :meth:`payload`)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._html = ""
        self._payload = b'{"entries": [], "rows": [], "extra": ""}'

    def set_html(self, html: str) -> None:
        """The HTML put into Drake's page before its ``</body>`` (a page loaded later gets it)."""
        with self._lock:
            self._html = html

    def publish(self, entries: list[dict], rows: list[dict], extra: str = "") -> None:
        """The captions the page shows: ``entries`` (``Narration.to_json()``), ``rows``
        (``Narration.timeline()``) and ``extra``, a line under the detail (empty: none)."""
        payload = json.dumps({"entries": entries, "rows": rows, "extra": extra}).encode()
        with self._lock:
            self._payload = payload

    def payload(self) -> bytes:
        with self._lock:
            return self._payload

    def inject(self, page: bytes) -> bytes:
        """``page`` (Drake's HTML) with the overlay before its last ``</body>`` (unchanged without one)."""
        with self._lock:
            html = self._html
        index = page.rfind(b"</body>")
        if not html or index < 0:
            return page
        return page[:index] + html.encode() + page[index:]
