"""A command's output: its log lines on stderr (:func:`log`), and the errors while writing its
output: a full disk, a closed pipe, a file that cannot grow.

:func:`guarded_stdout` turns an ``OSError`` while writing to stdout (a full disk, a closed pipe)
into an :class:`~sct_drake.errors.OutputError`, one line on stderr and exit status 2;
:func:`output_error` does the same for a disk error on a named file. Details: docs/design-notes.md.
"""

from __future__ import annotations

import contextlib
import errno
import os
import sys

from sct_drake.errors import OutputError

#: errno values that mean "the output cannot be written here", whatever the file.
DISK_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS})


def log(message: str) -> None:
    """One line of a command's log, on stderr (stdout holds only its result)."""
    print(message, file=sys.stderr, flush=True)


def output_error(error: OSError, path=None) -> OutputError | None:
    """An :class:`OutputError` naming ``path`` (else the error's own file name) when ``error`` is
    about the disk (:data:`DISK_ERRNOS`), else None."""
    if error.errno not in DISK_ERRNOS:
        return None
    where = path if path is not None else error.filename
    return OutputError(f"cannot write {where if where is not None else 'an output file'}: {error.strerror or error}")


class _GuardedStream:
    """A text stream whose write and flush raise :class:`OutputError` instead of ``OSError``."""

    def __init__(self, stream, name: str):
        self._stream = stream
        self._name = name
        self.failed = False

    def _fail(self, error: OSError) -> OutputError:
        self.failed = True
        if error.errno == errno.EPIPE:
            return OutputError(f"cannot write to {self._name}: the reading end was closed (a closed pipe)")
        return OutputError(f"cannot write to {self._name}: {error.strerror or error}")

    def write(self, text):
        try:
            return self._stream.write(text)
        except OSError as error:
            raise self._fail(error) from None

    def writelines(self, lines):
        for line in lines:
            self.write(line)

    def flush(self):
        try:
            return self._stream.flush()
        except OSError as error:
            raise self._fail(error) from None

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _silence(stream) -> None:
    """Point the file descriptor of ``stream`` at /dev/null (the real stdout only), so that the
    interpreter's flush at exit of what could not be written does not fail a second time."""
    if stream is not sys.__stdout__:
        return
    try:
        fd = stream.fileno()
        null = os.open(os.devnull, os.O_WRONLY)
    except (OSError, ValueError, AttributeError):
        return
    try:
        os.dup2(null, fd)
    except OSError:
        pass
    finally:
        os.close(null)


@contextlib.contextmanager
def guarded_stdout():
    """Within the block ``sys.stdout`` raises :class:`OutputError` where writing it fails; what
    the block printed is flushed at its end, however it ends (a ``SystemExit`` included), so that
    a failure is told here, not by the interpreter at exit."""
    original = sys.stdout
    guarded = _GuardedStream(original, "stdout")
    sys.stdout = guarded
    try:
        yield guarded
    finally:
        sys.stdout = original
        try:
            if not guarded.failed:
                guarded.flush()
        finally:
            if guarded.failed:
                _silence(original)
