"""sct_drake.apps.output: stdout that cannot be written (a full disk, a closed pipe) and a full disk
under an output file are one OutputError naming the stream or file; other OSErrors stay as they are."""

from __future__ import annotations

import errno
import io
import os
import sys

import pytest

from sct_drake.apps.output import guarded_stdout, output_error
from sct_drake.errors import OutputError, SctDrakeError


class Failing(io.StringIO):
    """A stream whose write or flush (``when``) raises ``error``."""

    def __init__(self, error: OSError, when: str = "write"):
        super().__init__()
        self.error, self.when = error, when

    def write(self, text):
        if self.when == "write":
            raise self.error
        return super().write(text)

    def flush(self):
        if self.when == "flush":
            raise self.error


def full() -> OSError:
    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_a_write_to_a_full_stdout_is_an_output_error_naming_stdout(monkeypatch):
    monkeypatch.setattr(sys, "stdout", Failing(full()))
    with pytest.raises(OutputError, match="^cannot write to stdout: No space left on device$"):
        with guarded_stdout():
            print("report")
    assert isinstance(sys.stdout, Failing)  # restored


def test_output_that_fails_only_when_flushed_is_told_at_the_end_of_the_block(monkeypatch):
    stream = Failing(full(), when="flush")
    monkeypatch.setattr(sys, "stdout", stream)
    with pytest.raises(OutputError, match="No space left on device"):
        with guarded_stdout():
            print("buffered")  # the write succeeds; the flush at the end does not
    assert stream.getvalue() == "buffered\n"


def test_a_closed_pipe_is_an_output_error_and_a_system_exit_still_flushes(monkeypatch):
    monkeypatch.setattr(sys, "stdout", Failing(BrokenPipeError(errno.EPIPE, os.strerror(errno.EPIPE)), when="flush"))
    with pytest.raises(OutputError, match=r"^cannot write to stdout: the reading end was closed \(a closed pipe\)$"):
        with guarded_stdout():
            print("help text")
            raise SystemExit(0)  # argparse's --help


def test_the_guard_passes_other_attributes_and_errors_through(monkeypatch):
    stream = io.StringIO()
    monkeypatch.setattr(sys, "stdout", stream)
    with pytest.raises(KeyError):
        with guarded_stdout() as guarded:
            assert sys.stdout is guarded and sys.stdout.isatty() is False and sys.stdout.getvalue() == ""
            print("a", "b", sep="-")
            raise KeyError("a bug keeps its exception")
    assert stream.getvalue() == "a-b\n" and sys.stdout is stream


def test_a_full_disk_under_a_file_names_the_file_and_other_os_errors_are_not_output_errors():
    assert str(output_error(OSError(errno.ENOSPC, "No space left on device", "/out/fig.png"))) == "cannot write /out/fig.png: No space left on device"
    assert str(output_error(OSError(errno.EDQUOT, "Disk quota exceeded"))) == "cannot write an output file: Disk quota exceeded"
    assert (
        str(output_error(OSError(errno.ENOSPC, "No space left on device"), path="replay.html")) == "cannot write replay.html: No space left on device"
    )
    assert output_error(FileNotFoundError(errno.ENOENT, "No such file or directory", "x")) is None
    assert output_error(PermissionError(errno.EACCES, "Permission denied")) is None
    assert issubclass(OutputError, SctDrakeError)


def test_the_command_line_turns_a_full_disk_under_an_output_file_into_one_line(monkeypatch, capsys):
    from sct_drake import cli

    def disk_full(args):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "diagrams/mug_table.svg")

    parser = cli.build_parser
    monkeypatch.setattr(cli, "build_parser", lambda only=None: _with_run(parser(only), disk_full))
    assert cli.main(["diagram", "mug_table"]) == 2
    assert capsys.readouterr().err == "sct-drake: error: cannot write diagrams/mug_table.svg: No space left on device\n"

    def a_bug(args):
        raise FileNotFoundError(errno.ENOENT, "No such file or directory", "models/x.urdf")

    monkeypatch.setattr(cli, "build_parser", lambda only=None: _with_run(parser(only), a_bug))
    with pytest.raises(FileNotFoundError):  # not about output: a bug keeps its traceback
        cli.main(["diagram", "mug_table"])


def _with_run(parser, run):
    """``parser`` whose subcommands all run ``run``."""
    parser.set_defaults(run=run)
    for action in parser._subparsers._group_actions:
        for sub in action.choices.values():
            sub.set_defaults(run=run)
    return parser
