"""The CSV trial log of a sweep, ``OUT/trials.csv``: recording, resuming and repairing it.

Every finished trial is appended at once (one write, then ``os.fsync``), completed with the spec's
inputs (:func:`complete_row`). A rerun reads the log first, drops a cut-off last line and rows that
do not parse, and skips the trials recorded; a log of another sweep is refused
(:meth:`TrialLog.refuse_other_sweep`). :func:`parse_bool` and :func:`parse_float` read cells back.
The rules: docs/design-notes.md.
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import Callable, Sequence

from sct_drake.errors import OptionError, OutputError

# Columns the sweep needs in every row (the trial function must return them).
REQUIRED_FIELDS = ("predicted_fail", "failed")
_LEADING_FIELDS = ("trial_id", "experiment", "seed", "sweep_seed")


# --------------------------------------------------------------------------------------------
# values


def parse_bool(value) -> bool | None:
    """``True``/``False`` from a CSV cell (``True``, ``false``, ``1``, ``0``, ...); ``None`` if blank."""
    if isinstance(value, bool):
        return value
    if value is None:
        return None
    if isinstance(value, (int, float)):
        return bool(value)
    text = str(value).strip().lower()
    if text in ("true", "1", "yes", "y", "t"):
        return True
    if text in ("false", "0", "no", "n", "f"):
        return False
    if text in ("", "none", "nan"):
        return None
    raise ValueError(f"not a boolean: {value!r}")


def parse_float(value) -> float | None:
    """A finite float from a CSV cell; ``None`` if blank, not a number, or not finite."""
    if value is None or value == "":
        return None
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _cell_text(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return " ".join(_cell_text(v) for v in value)
    return str(value)


# --------------------------------------------------------------------------------------------
# the CSV


class TrialLog:
    """``OUT/trials.csv``: read (and repaired) once, then appended to one fsync'ed row at a time."""

    def __init__(self, path: Path, log: Callable[[str], None] | None = None):
        self.path = Path(path)
        self._log = log or (lambda message: None)
        self.header: list[str] | None = None
        self.rows: list[dict] = []
        self.repaired: list[str] = []
        self._warned_keys: set[str] = set()
        self._load()

    @property
    def recorded_ids(self) -> set[str]:
        return {row["trial_id"] for row in self.rows}

    def _load(self) -> None:
        if not self.path.exists():
            return
        try:
            data = self.path.read_bytes()
            with open(self.path, "ab"):  # rows are appended to it
                pass
        except OSError as error:  # a directory of that name, no permission, ...
            raise OptionError(f"{self.path}: cannot read and append ({error.strerror or error}); use another --out") from None
        text = data.decode("utf-8", errors="replace")
        rewrite = False
        if text and not text.endswith("\n"):
            # A kill in the middle of a write: the last line has no newline. Drop it.
            cut = text.rfind("\n")
            text = text[: cut + 1] if cut >= 0 else ""
            self.repaired.append("a truncated last line")
            rewrite = True
        try:
            records = list(csv.reader(io.StringIO(text, newline="")))
        except csv.Error as error:
            raise OptionError(f"{self.path}: not a CSV file ({error}); use another --out") from None
        if records and records[0]:
            header = records[0]
            _check_header(self.path, header)
            self.header = header
            seen: set[str] = set()
            for number, record in enumerate(records[1:], start=2):  # record numbers (a cell may span lines)
                if not record:
                    continue
                if record == header:  # a repeated header line: not a row
                    self.repaired.append(f"a repeated header (record {number})")
                    rewrite = True
                    continue
                if record[:1] == ["trial_id"]:
                    raise OptionError(
                        f"{self.path}: record {number} is a second header, with other columns than the first; "
                        f"the rows after it cannot be read: use another --out"
                    )
                row = dict(zip(header, record))
                if len(record) != len(header) or not row.get("trial_id") or row["trial_id"] in seen or not _outcomes_parse(row):
                    self.repaired.append(f"malformed or duplicated row (record {number})")
                    rewrite = True
                    continue
                seen.add(row["trial_id"])
                self.rows.append(row)
        elif text:
            rewrite = True
        if rewrite:
            self._rewrite()
            self._log(f"repaired {self.path}: dropped {', '.join(self.repaired)}; {len(self.rows)} rows kept")

    def refuse_other_sweep(self, experiment: str, seed: int, *, mismatch: str = "none", driver: str = "automaton") -> None:
        """:class:`OptionError` if a recorded row is of another experiment, ``--seed``,
        ``--mismatch`` level or ``--driver`` (a row without the column: none, the Automaton)."""
        for row in self.rows:
            for column, wanted, default in (("mismatch", mismatch, "none"), ("driver", driver, "automaton")):
                if (row.get(column) or default) != wanted:
                    raise OptionError(
                        f"{self.path} was recorded with --{column} {row.get(column) or default}, not {wanted}; "
                        f"use the same to resume or another --out"
                    )
            if row.get("experiment") and row["experiment"] != experiment:
                raise OptionError(f"{self.path} holds '{row['experiment']}' trials, not '{experiment}'; use another --out")
            if row.get("sweep_seed", "") != "" and row["sweep_seed"] != str(seed):
                raise OptionError(
                    f"{self.path} was recorded with --seed {row['sweep_seed']}, not {seed}; use the same seed to resume or another --out"
                )

    def _format(self, values: Sequence) -> bytes:
        buffer = io.StringIO()
        csv.writer(buffer, lineterminator="\n").writerow([_cell_text(v) for v in values])
        return buffer.getvalue().encode("utf-8")

    def _rewrite(self) -> None:
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "wb") as f:
            if self.header:
                f.write(self._format(self.header))
                for row in self.rows:
                    f.write(self._format([row.get(k, "") for k in self.header]))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)
        if not self.header:
            self.path.unlink()

    def append(self, row: dict) -> None:
        """Write ``row`` (its keys in order) as one line; the header first if the file is new.
        :class:`~sct_drake.errors.OutputError` naming the file when it cannot be written."""
        data = b""
        if self.header is None:
            self.header = list(row)
            data += self._format(self.header)
        extra = [k for k in row if k not in self.header and k not in self._warned_keys]
        if extra:
            self._warned_keys.update(extra)
            self._log(f"warning: {self.path} has no column for {', '.join(extra)} (its header comes from its first row); dropped")
        data += self._format([row.get(k, "") for k in self.header])
        # One unbuffered write: a kill leaves either the whole line, or a line without newline
        # that the next run drops.
        try:
            with open(self.path, "ab", buffering=0) as f:
                f.write(data)
                os.fsync(f.fileno())
        except OSError as error:  # a full disk: the rows before this one are on disk
            raise OutputError(
                f"cannot append to {self.path}: {error.strerror or error} (the {len(self.rows)} rows before "
                f"are kept; free space and rerun the same command to run the rest)"
            ) from None
        self.rows.append({k: _cell_text(row.get(k, "")) for k in self.header})


def _check_header(path: Path, header: list[str]) -> None:
    """:class:`OptionError` unless ``header`` is the first line of a sweep CSV."""
    for name in ("trial_id",) + REQUIRED_FIELDS:
        if name not in header:
            raise OptionError(f"{path}: not a sweep CSV (no '{name}' column in its first line); use another --out")
    twice = sorted({name for name in header if header.count(name) > 1})
    if twice:
        raise OptionError(f"{path}: not a sweep CSV (column {', '.join(repr(n) for n in twice)} named twice in its first line); use another --out")


def _outcomes_parse(row: dict) -> bool:
    try:
        return all(parse_bool(row.get(name)) is not None for name in REQUIRED_FIELDS)
    except ValueError:
        return False


# --------------------------------------------------------------------------------------------
# rows


def _xyz(value) -> tuple:
    try:
        values = tuple(float(v) for v in value)
    except TypeError:
        return ()
    return values if len(values) == 3 else ()


def complete_row(result: dict, spec, sweep_seed: int) -> dict:
    """The CSV row of a trial: ``result`` with the spec's inputs added where it lacks them."""
    if not isinstance(result, dict):
        raise TypeError(f"the trial function returned {type(result).__name__}, not a dict")
    missing = [k for k in REQUIRED_FIELDS if k not in result]
    if missing:
        raise ValueError(f"the trial's row lacks {', '.join(missing)}")
    for key in REQUIRED_FIELDS:
        if parse_bool(result[key]) is None:
            raise ValueError(f"the trial's {key} is {result[key]!r}, not a boolean")
    extra = {
        "trial_id": spec.trial_id,
        "experiment": getattr(spec, "experiment", ""),
        "seed": getattr(spec, "seed", ""),
        "scenario": getattr(spec, "scenario", ""),
    }
    for name, value in zip(("cell_x", "cell_y", "cell_z"), _xyz(getattr(spec, "cell", ()))):
        extra[name] = value
    for name, value in zip(("object_x", "object_y", "object_z"), _xyz(getattr(spec, "object_xyz", ()))):
        extra[name] = value
    if getattr(spec, "start", ""):
        extra["start"] = spec.start
    for name, value in zip(("activation_dx", "activation_dy", "activation_dz"), _xyz(getattr(spec, "activation_offset", ()))):
        extra[name] = value
    row = {k: result[k] for k in _LEADING_FIELDS if k in result}
    row.update(result)
    row["trial_id"] = spec.trial_id  # the resume key: always the spec's
    for key, value in extra.items():
        row.setdefault(key, value)
    row["sweep_seed"] = sweep_seed
    ordered = {k: row[k] for k in _LEADING_FIELDS if k in row}
    ordered.update(row)
    return ordered
