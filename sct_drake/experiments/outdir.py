"""A sweep's output directory: its lock and its cache of trial specs.

:class:`OutLock` holds an exclusive ``fcntl.flock`` on ``OUT/.lock`` for the whole sweep (a second
sweep into ``OUT`` is refused at once, naming the owner's pid). :func:`cached_specs` keeps the drawn
trial specs in ``OUT/specs-<experiment>-n<trials>-seed<seed>.json`` with a fingerprint of what they
are drawn from, and draws again when it does not match. Details: docs/design-notes.md.
"""

from __future__ import annotations

import dataclasses
import fcntl
import hashlib
import json
import os
import sys
import time
from pathlib import Path
from typing import Callable

from sct_drake.errors import OptionError

LOCK_NAME = ".lock"
SPEC_CACHE_VERSION = 1


# --------------------------------------------------------------------------------------------
# the lock


class OutLock:
    """An exclusive, non-blocking ``flock`` on ``OUT/.lock`` holding the owner's pid (a context manager)."""

    def __init__(self, directory: str | os.PathLike):
        self.directory = Path(directory)
        self.path = self.directory / LOCK_NAME
        self._fd: int | None = None

    def acquire(self) -> "OutLock":
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as error:
            raise OptionError(f"--out '{self.directory}': cannot create the lock file {self.path} ({error.strerror or error})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = _read_owner(fd)
            os.close(fd)
            raise OptionError(
                f"--out '{self.directory}' is in use by another sweep (pid {owner or 'unknown'}, lock {self.path}); "
                f"wait for it to finish or use another --out"
            ) from None
        except OSError as error:
            os.close(fd)
            raise OptionError(f"--out '{self.directory}': cannot lock {self.path} ({error.strerror or error})") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            try:
                os.ftruncate(fd, 0)  # still ours: no pid is left behind
            finally:
                os.close(fd)  # drops the lock

    def __enter__(self) -> "OutLock":
        return self.acquire()

    def __exit__(self, *exc) -> bool:
        self.release()
        return False


def _read_owner(fd: int) -> str | None:
    """The pid in a held lock file (the owner writes it right after locking: wait briefly for it)."""
    deadline = time.monotonic() + 0.3
    while True:
        text = os.pread(fd, 32, 0).decode("ascii", errors="replace").strip()
        if text.isdigit() or time.monotonic() > deadline:
            return text if text.isdigit() else None
        time.sleep(0.02)


# --------------------------------------------------------------------------------------------
# the spec cache


def spec_cache_path(out_dir: Path, experiment: str, n_trials: int, seed: int, scenario: str | None = None) -> Path:
    on = "" if scenario is None else f"-{Path(scenario).stem}"
    return Path(out_dir) / f"specs-{experiment}{on}-n{int(n_trials)}-seed{int(seed)}.json"


def _fingerprint(experiment: str, scenario: str | None = None) -> str:
    from sct_drake.experiments.table1 import trial
    from sct_drake.scene.scenario import scenario_path

    digest = hashlib.sha256(f"v{SPEC_CACHE_VERSION} {experiment}".encode())
    digest.update(Path(trial.__file__).read_bytes())
    digest.update(scenario_path(scenario or trial.EXPERIMENT_SCENARIOS[experiment]).read_bytes())
    return digest.hexdigest()


def _spec_from_json(data: dict):
    from sct_drake.experiments.table1.trial import TrialSpec

    names = {f.name for f in dataclasses.fields(TrialSpec)}
    if set(data) != names:
        raise ValueError(f"fields {sorted(data)}")
    return TrialSpec(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})


def cached_specs(
    out_dir: Path,
    experiment: str,
    n_trials: int,
    seed: int,
    build: Callable[..., list],
    log: Callable[[str], None],
    stream=None,
    progress: bool = True,
    scenario: str | None = None,
) -> list:
    """The specs of ``build(experiment, n_trials, seed, progress=...)``, from the cache file of
    ``out_dir`` when it matches (see docs/design-notes.md), else built and cached."""
    from sct_drake.experiments.table1.trial import TrialSpec

    path = spec_cache_path(out_dir, experiment, n_trials, seed, scenario)
    fingerprint = _fingerprint(experiment, scenario)
    if path.exists():
        try:
            data = json.loads(path.read_text())
            if data.get("fingerprint") == fingerprint:
                specs = [_spec_from_json(item) for item in data["specs"]]
                log(f"sweep {experiment}: {len(specs)} trial specs read from {path}")
                return specs
            log(f"note: {path} was drawn by other code or another scenario; drawing the specs again")
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as error:
            log(f"note: {path} is unreadable ({type(error).__name__}: {error}); drawing the specs again")
    started = time.perf_counter()
    line = ProgressLine(f"sweep {experiment}: drawing the trial specs (cached in {path} for reruns)", stream=stream, enabled=progress)
    try:
        specs = list(build(experiment, n_trials, seed, progress=line.update, **({} if scenario is None else {"scenario": scenario})))
    finally:
        line.close()
    log(f"sweep {experiment}: {len(specs)} trial specs drawn in {time.perf_counter() - started:.0f} s")
    if specs and all(type(spec) is TrialSpec for spec in specs):
        tmp = path.with_name(path.name + ".tmp")
        payload = {
            "experiment": experiment,
            "trials": int(n_trials),
            "seed": int(seed),
            "fingerprint": fingerprint,
            "specs": [dataclasses.asdict(spec) for spec in specs],
        }
        try:
            tmp.write_text(json.dumps(payload) + "\n")
            os.replace(tmp, path)
        except OSError as error:
            log(f"note: could not cache the specs in {path} ({error.strerror or error})")
    return specs


class ProgressLine:
    """``<title>: <what> k/n`` on stderr: rewritten in place on a terminal, every tenth step otherwise."""

    def __init__(self, title: str, stream=None, enabled: bool = True):
        self.title = title
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._open = False
        self._write(self.title, newline=True)

    def _write(self, text: str, newline: bool = False) -> None:
        if not self.enabled:
            return
        if self.tty and not newline:
            self.stream.write("\r" + text + "\033[K")
            self._open = True
        else:
            if self._open:
                self.stream.write("\n")
                self._open = False
            self.stream.write(text + "\n")
        self.stream.flush()

    def update(self, done: int, total: int, what: str = "") -> None:
        step = max(1, total // 10)
        if self.tty or done == total or done % step == 0:
            self._write(f"  {what + ' ' if what else ''}{done}/{total}")

    def close(self) -> None:
        if self._open:
            self.stream.write("\n")
            self.stream.flush()
            self._open = False
