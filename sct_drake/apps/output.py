"""A command's output: its log lines on stderr (:func:`log`), and the errors while writing its
output: a full disk, a closed pipe, a file that cannot grow.

The command line (``sct_drake.cli.main``) runs every subcommand inside :func:`guarded_stdout`: an
``OSError`` while writing to stdout, at any ``print`` or at the final flush, becomes an
:class:`~sct_drake.errors.OutputError` ("cannot write to stdout: No space left on device"), which
``main`` prints as one line on stderr with exit status 2, like any other user-side problem. A
closed pipe (``sct-drake check --json | head -c0``) is treated the same way, one line and status
2, rather than the silent death by SIGPIPE of some tools; afterwards stdout is pointed at
``/dev/null`` so that the interpreter's own flush at exit finds nothing left to fail on.

:func:`output_error` turns an ``OSError`` that is about the disk (full, over quota, a file too
large, a read-only file system) into an :class:`~sct_drake.errors.OutputError` naming the file
(when the error knows it); any other ``OSError`` is not a matter of output and stays as it is.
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
