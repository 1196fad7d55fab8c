"""The one error base class of the package.

Every mistake a user can make (a malformed scenario or template, an unknown task, a bad option
value, an output path that cannot be written) raises a subclass of :class:`SctDrakeError` with a
one-line message that names the file, field or option. The command line turns any of them into
that line on stderr and exit status 2; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations


class SctDrakeError(ValueError):
    """A user's mistake, with a one-line message naming the file, field or option."""


class OptionError(SctDrakeError):
    """A command-line option or function argument has a value that cannot be used."""


class OutputError(SctDrakeError):
    """An output cannot be written (a full disk, a closed pipe); the message names the file or stream."""


def read_text_file(path, *, what: str, error: type[SctDrakeError] = SctDrakeError) -> str:
    """The UTF-8 text of a user's file, or ``error`` naming the file: unreadable, or not text.
    ``what``: the kind of file, for the message ("scenario (YAML)")."""
    from pathlib import Path

    path = Path(path)
    try:
        return path.read_bytes().decode("utf-8")
    except OSError as problem:
        raise error(f"{path}: cannot read the {what}: {problem.strerror or problem}") from None
    except UnicodeDecodeError:
        raise error(f"{path}: not a text file (a {what})") from None
