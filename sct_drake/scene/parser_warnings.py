"""Drake's parser warnings about a model, said once per process.

Drake reports what a model file holds that it ignores (an unsupported tag, a mechanical
reduction) each time the file is parsed: as a ``warning:`` record of the ``drake`` logger, naming
the file and line. The planner, the simulation, ``setup`` and its self-test each parse a model, so
a vendor's URDF with a few such tags printed the same lines dozens of times (a PR2 ``setup``: 554
lines, 34 different). :func:`say_once` lets each such record through the first time only; every
other record of the logger passes unchanged.
"""

from __future__ import annotations

import logging

#: What marks a parser's record about a model file (``FILE:LINE: warning: ...``).
PARSER_MARK = ": warning: "


class OncePerMessage(logging.Filter):
    """Passes a parser warning (:data:`PARSER_MARK`) the first time its text is seen; others always."""

    def __init__(self):
        super().__init__()
        self._seen: set[str] = set()

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        if PARSER_MARK not in message:
            return True
        if message in self._seen:
            return False
        self._seen.add(message)
        return True


def say_once(logger: logging.Logger | None = None) -> OncePerMessage:
    """Installs the filter on ``logger`` (default: ``drake``'s), once; returns it."""
    logger = logger or logging.getLogger("drake")
    for existing in logger.filters:
        if isinstance(existing, OncePerMessage):
            return existing
    once = OncePerMessage()
    logger.addFilter(once)
    return once
