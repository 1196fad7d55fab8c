"""Values of command-line options, checked at the edge before any work is done.

The ``argparse`` type functions below (:func:`seed`, :func:`port`, :func:`positive_int`,
:func:`trial_count`, :func:`positive_seconds`, :func:`length_up_to`, :func:`output_file`,
:func:`nonempty`) raise ``argparse.ArgumentTypeError`` (one line, exit status 2);
:func:`check_output_file`, :func:`check_output_directory` and :func:`check_port_free` do the same
checks outside argparse, raising :class:`~sct_drake.errors.OptionError`; :func:`task_of` checks
``--task``. Output paths are checked by trying, not by permission bits (docs/design-notes.md).
"""

from __future__ import annotations

import argparse
import math
import os
import socket
import tempfile
from pathlib import Path

from sct_drake.errors import OptionError

#: Largest TCP port number.
MAX_PORT = 65535
#: Most trials one command accepts (the paper ran 447; a trial takes seconds to a minute): more
#: is taken for a typo, which would otherwise allocate specs until memory runs out.
MAX_TRIALS = 100_000
#: Longest duration or time limit accepted (s, one day): 1e300 would be a run that never ends.
MAX_SECONDS = 86_400.0


def _integer(text: str, low: int, high: int | None = None, *, allowed: str = "") -> int:
    """``text`` as an int in low..high (no upper bound if None); the error says ``must be
    <allowed>`` (default: the bound that was crossed)."""
    try:
        value = int(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"invalid int value: '{text}'") from None
    if value < low or (high is not None and value > high):
        bound = f">= {low}" if value < low else f"at most {high}"
        raise argparse.ArgumentTypeError(f"must be {allowed or bound}, got {value}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1 (trials, workers, samples)."""
    return _integer(text, 1)


def trial_count(text: str) -> int:
    """A number of trials in 1..MAX_TRIALS."""
    return _integer(text, 1, MAX_TRIALS)


def seed(text: str) -> int:
    """A seed: an integer >= 0 (numpy's seed sequences take no negative entropy)."""
    return _integer(text, 0)


def port(text: str) -> int:
    """A TCP port number in 0..65535 (0: any free port)."""
    return _integer(text, 0, MAX_PORT, allowed=f"a port number in 0..{MAX_PORT}")


def positive_seconds(text: str) -> float:
    """A duration in (0, MAX_SECONDS] seconds (NaN, inf, zero and negative values are refused)."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"invalid float value: '{text}'") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds > 0, got {text}")
    if value > MAX_SECONDS:
        raise argparse.ArgumentTypeError(f"must be at most {MAX_SECONDS:.0f} s (a day), got {text}")
    return value


def length_up_to(upper_m: float, what: str = "length"):
    """The argparse type of a ``what`` in (0, ``upper_m``] metres (NaN, inf, zero and negative
    values are refused)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"invalid float value: '{text}'") from None
        if not (math.isfinite(value) and 0.0 < value <= upper_m):
            raise argparse.ArgumentTypeError(f"must be a {what} in (0, {upper_m:g}] m, got {text}")
        return value

    return parse


def nonempty(text: str) -> str:
    """A name that is not empty or blank (a task id, a scheduler address)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must not be empty")
    return text


def _problem_with_output_file(path: Path) -> str | None:
    """Why ``path`` cannot be written as a file (the words that follow the quoted path), or None."""
    if str(path) == "" or path.is_dir():
        return " is a directory, not a file"
    parent = path.parent
    if not parent.exists():
        return f": the directory '{parent}' does not exist"
    if not parent.is_dir():
        return f": '{parent}' is not a directory"
    try:
        if path.exists():
            if path.is_file():
                with open(path, "ab"):
                    pass
            elif not os.access(path, os.W_OK):
                return " is not writable"
        else:
            with open(path, "xb"):
                pass
            path.unlink()
    except OSError as error:
        return f": cannot be written ({error.strerror or error})"
    return None


def check_output_file(path, option: str) -> Path:
    """``path`` as a Path; :class:`OptionError` naming ``option`` unless it can be written as a file."""
    path = Path(path)
    problem = _problem_with_output_file(path)
    if problem:
        raise OptionError(f"{option} '{path}'{problem}")
    return path


def output_file(text: str) -> Path:
    """argparse type of an output file path (see docs/design-notes.md)."""
    problem = _problem_with_output_file(Path(text))
    if problem:
        raise argparse.ArgumentTypeError(f"'{text}'{problem}")
    return Path(text)


def check_output_directory(path, option: str = "--out") -> Path:
    """``path`` as a directory, created (with its parents) if missing; :class:`OptionError` naming
    ``option`` when it is a file, cannot be created, or a file cannot be created inside it."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OptionError(f"{option} '{path}' is a file, not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OptionError(f"{option} '{path}': cannot create the directory ({error.strerror or error})") from None
    try:
        with tempfile.NamedTemporaryFile(dir=path, prefix=".sct-drake-probe-"):
            pass
    except OSError:
        raise OptionError(f"{option} '{path}': the directory is not writable") from None
    return path


def check_port_free(number: int, option: str = "--port") -> None:
    """:class:`OptionError` unless a server can listen on TCP port ``number`` (0: always)."""
    if number == 0:
        return
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        try:
            probe.bind(("", number))
        except OSError as error:
            raise OptionError(
                f"{option} {number}: cannot listen on this port ({error.strerror or error}); choose another or 0 for any free port"
            ) from None


def task_of(scenario, task: str | None) -> str:
    """The task to run: ``task``, or the scenario's only one; :class:`ScenarioError` naming the
    scenario's tasks when it is not one of them (checked before anything is built)."""
    from sct_drake.scene.scenario import ScenarioError
    from sct_drake.scene.tasks import template_for_class

    known = [item.id for item in scenario.objects if template_for_class(item.object_class) is not None]
    if task is None:
        if len(known) != 1:
            raise ScenarioError(f"{scenario.source}: {len(known)} tasks ({', '.join(known) or 'none'}); choose one with --task")
        return known[0]
    if task not in known:
        raise ScenarioError(f"{scenario.source}: unknown task '{task}' (tasks: {', '.join(known) or 'none'})")
    return task


def module_main(add_arguments, prog: str, doc: str, argv=None) -> int:
    """``main`` of an experiment module run as ``python -m PROG``: its parser (``add_arguments``
    adds the options and a ``run`` default), the module docstring's first paragraph as the
    description, and an :class:`OptionError` as a one-line error with exit status 2."""
    parser = add_arguments(argparse.ArgumentParser(prog=prog, description=doc.split("\n\n")[0]))
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except OptionError as error:
        parser.exit(2, f"{parser.prog}: error: {error}\n")


def lcm_url(text: str) -> str:
    """argparse type of an LCM URL: ``provider://...`` with a provider LCM has."""
    from sct_drake.scene.drivers import lcm_url_problem

    problem = lcm_url_problem(text)
    if problem:
        raise argparse.ArgumentTypeError(problem)
    return text
