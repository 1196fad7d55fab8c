"""``sct-drake sweep``: the activation sweeps of the paper (sec. VI-A, VI-B; Table I, Fig. 8, Fig. 9).

One *trial* is one call of :func:`sct_drake.experiments.trial.run_trial` on a ``TrialSpec``: the
feasibility prediction (steps A1-A2) and the ground truth (the Automaton completing the task in
the closed-loop simulation), returned as one flat CSV row. This module only schedules trials,
records them, and turns the recorded rows into the paper's metrics and figures:

* ``drawer-v`` (sec. VI-A, Fig. 8): the specs of ``drawer_v_specs(n, seed)`` (the bar on a grid in
  yz at fixed x values; default ``n`` = 400, the paper ran 447);
* ``mug`` (sec. VI-B, Fig. 9): the specs of ``mug_specs(n, seed)`` (20 by default: two start
  configurations, the EE activation position varied about a nominal one).

Execution. Trials run in worker processes of a ``concurrent.futures.ProcessPoolExecutor`` with the
``spawn`` start method (pydrake objects do not survive ``fork``; each worker imports the trial
module afresh), ``workers`` of them; or, with ``scheduler=ADDRESS``, on a Dask distributed cluster
(``dask.distributed.Client(ADDRESS)``, ``client.submit(trial_function, spec)``, ``as_completed``;
the optional extra ``sct-drake[dask]``; every Dask worker needs ``sct-drake`` installed). Worker
processes of the local pool ignore SIGINT; on Ctrl-C (or SIGTERM) the main process cancels what is
queued, terminates the workers and re-raises ``KeyboardInterrupt``: the trials that were running
are lost, every finished one is already on disk. A worker that dies (a crash inside Drake) breaks
the pool; its unfinished trials are then re-queued on a fresh pool, at most
``MAX_POOL_RESTARTS`` times. A trial that raises an ordinary exception is logged, not recorded (a
rerun retries it) and listed in the report's ``errors``.

Recording. Every finished trial is appended to ``OUT/trials.csv`` at once, as one unbuffered
write followed by ``os.fsync`` (the header is written once, with the first row). To each row the
sweep adds, where the trial function did not set them itself, the inputs it knows from the spec:
``trial_id``, ``experiment``, ``seed``, ``scenario``, ``cell_x/y/z``, ``object_x/y/z``,
``start``, ``activation_dx/dy/dz``, and always ``sweep_seed`` (the sweep's ``--seed``). The CSV's
columns are those of its first row; a later row with other keys is written with the missing
fields empty and the extra ones dropped (a warning names them), so ``run_trial`` should return the
same keys for every trial.

Resuming. A rerun with the same ``OUT`` reads the CSV first: a last line cut short by a kill (no
final newline) is dropped, and so is any row that does not parse (wrong field count, a duplicated
``trial_id``), rewriting the file atomically; the trial ids recorded are then skipped. A CSV of
another experiment, or recorded with another ``--seed``, is refused (``ScenarioError``), since
trial ids alone would not tell the draws apart. Metrics and plots are computed from the CSV's rows
whose ``trial_id`` is in the current spec list (rows of other specs, e.g. of a larger earlier
sweep, stay in the file and are counted as ``ignored_rows``).

Metrics (the paper's, sec. VI-A; positive = predicted to fail, ground truth = ``failed``):
accuracy = correct predictions / trials; recall = true positives / ground-truth failures;
precision = true positives / predicted failures; ``failure_share`` = failures / trials; a zero
denominator gives ``None`` (JSON null). A row whose ``valid`` column is false (the trial found no
start configuration by IK, so no SCT was activated and nothing was predicted) stays in the CSV
but is not a trial of the metrics or the plots; the report counts such rows as ``invalid``.
Written to ``OUT/metrics.json`` together with the counts (trials, failed, predicted_fail, tp, fp,
tn, fn), per-group metrics (drawer-v: per ``cell_x``; mug: per ``start``), mean timings, the
reasons' counts and Table I's values of the paper.

Plots (matplotlib, the ``plots`` extra; drawn with the Agg canvas, pyplot is never imported):
drawer-v -> ``OUT/fig8_heatmaps.png``: left, the ground-truth success rate (%) per (y, z) cell
aggregated over x, with the trial count in each box; right, the share of correct predictions
(%) per cell, annotated with its FP and FN counts. mug -> ``OUT/fig9_mug.png``: the activation
offsets (the two axes along which they vary most), marker = prediction (``o`` predicted success,
``x`` predicted failure), colour = ground truth (green success, red failure), one panel per start
configuration.
"""

from __future__ import annotations

import concurrent.futures as cf
from concurrent.futures.process import BrokenProcessPool
import csv
import io
import json
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Callable, Iterable, Sequence

from sct_drake.scenario import ScenarioError

EXPERIMENTS = ("drawer-v", "mug")
DEFAULT_TRIALS = {"drawer-v": 400, "mug": 20}
CSV_NAME = "trials.csv"
METRICS_NAME = "metrics.json"
PLOT_NAMES = {"drawer-v": "fig8_heatmaps.png", "mug": "fig9_mug.png"}
MAX_POOL_RESTARTS = 3

# Table I of the paper: trials (failed), accuracy, recall, precision of the infeasibility prediction.
PAPER_TABLE_I = {
    "drawer-v": {"label": "Simulation (Drawer-V)", "trials": 447, "failed": 280, "accuracy": 0.76, "recall": 0.89, "precision": 0.76},
    "mug": {"label": "Real robot (Mug)", "trials": 20, "failed": 9, "accuracy": 0.80, "recall": 0.89, "precision": 0.73},
}

# Columns the sweep needs in every row (the trial function must return them).
REQUIRED_FIELDS = ("predicted_fail", "failed")
_LEADING_FIELDS = ("trial_id", "experiment", "seed", "sweep_seed")

TrialFunction = Callable[[object], dict]


def default_out(experiment: str) -> Path:
    """``results/<experiment>/`` (relative to the working directory)."""
    return Path("results") / experiment


def default_specs(experiment: str, n_trials: int, seed: int) -> list:
    """The spec list of an experiment: ``drawer_v_specs`` or ``mug_specs`` of the trial module."""
    from sct_drake.experiments import trial

    if experiment == "drawer-v":
        return list(trial.drawer_v_specs(n_trials, seed))
    if experiment == "mug":
        return list(trial.mug_specs(n_trials, seed))
    raise ValueError(f"unknown experiment '{experiment}' (experiments: {', '.join(EXPERIMENTS)})")


def default_trial_function() -> TrialFunction:
    from sct_drake.experiments.trial import run_trial

    return run_trial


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


def _float(value) -> float | None:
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


def _ratio(num: int, den: int) -> float | None:
    return num / den if den else None


# --------------------------------------------------------------------------------------------
# metrics


def compute_metrics(rows: Iterable[dict]) -> dict:
    """The paper's prediction metrics over ``rows`` (dicts with ``predicted_fail`` and ``failed``).

    Positive = predicted to fail. Returns ``trials``, ``failed``, ``predicted_fail``, ``tp``,
    ``fp``, ``tn``, ``fn``, ``accuracy``, ``recall``, ``precision``, ``failure_share`` (``None``
    where the denominator is zero). Values may be bools or their CSV text.
    """
    tp = fp = tn = fn = 0
    for row in rows:
        predicted = parse_bool(row.get("predicted_fail"))
        failed = parse_bool(row.get("failed"))
        if predicted is None or failed is None:
            raise ValueError(f"row {row.get('trial_id', '?')}: predicted_fail and failed must be booleans")
        if predicted and failed:
            tp += 1
        elif predicted:
            fp += 1
        elif failed:
            fn += 1
        else:
            tn += 1
    trials = tp + fp + tn + fn
    failed = tp + fn
    predicted_fail = tp + fp
    return {
        "trials": trials,
        "failed": failed,
        "predicted_fail": predicted_fail,
        "tp": tp,
        "fp": fp,
        "tn": tn,
        "fn": fn,
        "accuracy": _ratio(tp + tn, trials),
        "recall": _ratio(tp, failed),
        "precision": _ratio(tp, predicted_fail),
        "failure_share": _ratio(failed, trials),
    }


def valid_rows(rows: Iterable[dict]) -> list[dict]:
    """The rows that are trials of the metrics: all but those whose ``valid`` column is false
    (a trial that found no start configuration: no SCT was activated, nothing was predicted)."""
    kept = []
    for row in rows:
        try:
            valid = parse_bool(row.get("valid", True))
        except ValueError:
            valid = True
        if valid is not False:
            kept.append(row)
    return kept


def _group_key(experiment: str) -> str:
    return "cell_x" if experiment == "drawer-v" else "start"


def metrics_report(experiment: str, rows: Sequence[dict]) -> dict:
    """:func:`compute_metrics` plus per-group metrics, mean timings, reasons and the paper's values."""
    report = compute_metrics(rows)
    key = _group_key(experiment)
    groups: dict[str, list[dict]] = {}
    for row in rows:
        groups.setdefault(str(row.get(key, "")), []).append(row)
    report["groups"] = {"by": key, "metrics": {name: compute_metrics(g) for name, g in sorted(groups.items())}}
    timing = {}
    for field in ("time_prediction_s", "time_simulation_s"):
        values = [v for v in (_float(row.get(field)) for row in rows) if v is not None]
        if values:
            timing[field] = {"mean": sum(values) / len(values), "max": max(values), "n": len(values)}
    report["timing_s"] = timing
    for field in ("prediction_reason", "ground_truth_reason"):
        counts = Counter(str(row.get(field) or "") for row in rows)
        counts.pop("", None)
        report[f"{field}s"] = dict(counts.most_common())
    report["paper"] = PAPER_TABLE_I.get(experiment)
    return report


def format_metrics(experiment: str, report: dict) -> str:
    """A small table: ours beside Table I of the paper."""

    def fmt(x, digits=2):
        return "-" if x is None else f"{x:.{digits}f}"

    paper = PAPER_TABLE_I[experiment]
    lines = [
        "Table I: effectiveness of the infeasibility prediction (positive = predicted to fail)",
        f"{'':<30}{'trials(failed)':<16}{'accuracy':>9}{'recall':>9}{'precision':>10}",
        f"{'ours (' + experiment + ')':<30}{str(report['trials']) + '(' + str(report['failed']) + ')':<16}"
        f"{fmt(report['accuracy']):>9}{fmt(report['recall']):>9}{fmt(report['precision']):>10}",
        f"{'paper: ' + paper['label']:<30}{str(paper['trials']) + '(' + str(paper['failed']) + ')':<16}"
        f"{fmt(paper['accuracy']):>9}{fmt(paper['recall']):>9}{fmt(paper['precision']):>10}",
        f"confusion: TP {report['tp']}  FP {report['fp']}  TN {report['tn']}  FN {report['fn']}; "
        f"failure share {fmt(report['failure_share'])}",
    ]
    if report.get("invalid"):
        lines.append(f"not counted: {report['invalid']} trials without a start configuration (valid = False)")
    if report.get("errors"):
        lines.append(f"not recorded: {len(report['errors'])} trials raised (a rerun retries them)")
    groups = report.get("groups", {})
    if len(groups.get("metrics", {})) > 1:
        for name, m in groups["metrics"].items():
            lines.append(f"  {groups['by']} = {name or '-'}: {m['trials']}({m['failed']}) accuracy {fmt(m['accuracy'])} "
                         f"recall {fmt(m['recall'])} precision {fmt(m['precision'])}")
    for field, label in (("time_prediction_s", "prediction (A1-A2)"), ("time_simulation_s", "simulation")):
        t = report.get("timing_s", {}).get(field)
        if t:
            lines.append(f"mean time, {label}: {t['mean']:.2f} s (max {t['max']:.2f} s)")
    return "\n".join(lines)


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
        data = self.path.read_bytes()
        text = data.decode("utf-8", errors="replace")
        rewrite = False
        if text and not text.endswith("\n"):
            # A kill in the middle of a write: the last line has no newline. Drop it.
            cut = text.rfind("\n")
            text = text[: cut + 1] if cut >= 0 else ""
            self.repaired.append("a truncated last line")
            rewrite = True
        records = list(csv.reader(io.StringIO(text, newline="")))
        if records and records[0]:
            header = records[0]
            if "trial_id" not in header:
                raise ScenarioError(f"{self.path}: not a sweep CSV (no 'trial_id' column); use another --out")
            self.header = header
            seen: set[str] = set()
            for number, record in enumerate(records[1:], start=2):
                if not record:
                    continue
                row = dict(zip(header, record))
                if len(record) != len(header) or not row.get("trial_id") or row["trial_id"] in seen:
                    self.repaired.append(f"malformed or duplicated row on line {number}")
                    rewrite = True
                    continue
                seen.add(row["trial_id"])
                self.rows.append(row)
        elif text:
            rewrite = True
        if rewrite:
            self._rewrite()
            self._log(f"repaired {self.path}: dropped {', '.join(self.repaired)}; {len(self.rows)} rows kept")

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
        """Write ``row`` (its keys in order) as one line; the header first if the file is new."""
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
        with open(self.path, "ab", buffering=0) as f:
            f.write(data)
            os.fsync(f.fileno())
        self.rows.append({k: _cell_text(row.get(k, "")) for k in self.header})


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


# --------------------------------------------------------------------------------------------
# progress


class Progress:
    """``[done/total] pct  rate  eta  failed k  predicted k`` on a stream (stderr)."""

    def __init__(self, total: int, done: int, stream=None, enabled: bool = True):
        self.total, self.done, self.resumed = total, done, done
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.start = time.perf_counter()
        self.failed = self.predicted = self.errors = self.invalid = 0
        self._step = max(1, total // 20)
        self._open_line = False

    def update(self, row: dict | None) -> None:
        self.done += 1
        if row is None:
            self.errors += 1
        elif not valid_rows([row]):
            self.invalid += 1
        else:
            self.failed += bool(parse_bool(row.get("failed")))
            self.predicted += bool(parse_bool(row.get("predicted_fail")))
        if self.enabled and (self.tty or self.done == self.total or (self.done - self.resumed) % self._step == 0):
            self._write()

    def _write(self) -> None:
        run = self.done - self.resumed
        elapsed = time.perf_counter() - self.start
        pct = 100.0 * self.done / self.total if self.total else 100.0
        rate = f"{elapsed / run:.1f} s/trial" if run else "-"
        eta = _hms(elapsed / run * (self.total - self.done)) if run else "-"
        text = (f"[{self.done}/{self.total}] {pct:3.0f}%  {rate}  elapsed {_hms(elapsed)}  eta {eta}  "
                f"failed {self.failed}  predicted-fail {self.predicted}" + (f"  invalid {self.invalid}" if self.invalid else "")
                + (f"  errors {self.errors}" if self.errors else ""))
        if self.tty:
            self.stream.write("\r" + text + "\033[K")
            self._open_line = True
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def message(self, text: str) -> None:
        """A log line that does not tear the bar."""
        if self._open_line:
            self.stream.write("\n")
            self._open_line = False
        self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self._open_line:
            self.stream.write("\n")
            self.stream.flush()
            self._open_line = False


def _hms(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


# --------------------------------------------------------------------------------------------
# execution


def _worker_init() -> None:
    # Ctrl-C reaches the whole process group: let the main process alone decide what to stop.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class _SigtermAsInterrupt:
    """Within the block, SIGTERM raises KeyboardInterrupt in the main thread (restored after)."""

    def __enter__(self):
        self._previous = None
        if threading.current_thread() is threading.main_thread():
            def handler(signum, frame):
                raise KeyboardInterrupt(f"signal {signum}")

            self._previous = signal.signal(signal.SIGTERM, handler)
        return self

    def __exit__(self, *exc):
        if self._previous is not None:
            signal.signal(signal.SIGTERM, self._previous)
        return False


def _terminate_pool(executor: cf.ProcessPoolExecutor) -> None:
    processes = list((getattr(executor, "_processes", None) or {}).values())
    executor.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout=5)


def _run_local(specs, trial_function, workers, handle_result, handle_error, log) -> None:
    """Run ``specs`` on a spawn-context process pool; re-queue the trials of a broken pool."""
    context = multiprocessing.get_context("spawn")
    queue = list(specs)
    restarts = 0
    while queue:
        executor = cf.ProcessPoolExecutor(max_workers=min(workers, len(queue)), mp_context=context, initializer=_worker_init)
        broken: list = []
        try:
            futures = {executor.submit(trial_function, spec): spec for spec in queue}
            for future in cf.as_completed(futures):
                spec = futures[future]
                try:
                    result = future.result()
                except BrokenProcessPool:
                    broken.append(spec)
                    continue
                except Exception as error:  # noqa: BLE001 - a trial's bug must not stop the sweep
                    handle_error(spec, error)
                    continue
                handle_result(spec, result)
        except BaseException:
            _terminate_pool(executor)
            raise
        executor.shutdown(wait=True)
        queue = broken
        if queue:
            restarts += 1
            if restarts > MAX_POOL_RESTARTS:
                for spec in queue:
                    handle_error(spec, RuntimeError("a worker process died while running this trial (pool broken too often)"))
                return
            log(f"a worker process died; re-queueing {len(queue)} unfinished trials on a fresh pool ({restarts}/{MAX_POOL_RESTARTS})")


def _connect_dask(address: str):
    try:
        from dask.distributed import Client
    except ImportError:
        raise ScenarioError("--scheduler needs dask.distributed: pip install 'sct-drake[dask]'") from None
    try:
        return Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as error:
        raise ScenarioError(f"cannot connect to the Dask scheduler at '{address}': {error}") from None


def _run_dask(specs, trial_function, client, handle_result, handle_error, log) -> None:
    from dask.distributed import as_completed

    futures = {}
    try:
        log(f"dask: scheduler {client.scheduler.address}, {len(client.scheduler_info().get('workers', {}))} workers")
        for spec in specs:
            future = client.submit(trial_function, spec, pure=False, key=f"sct-trial-{spec.trial_id}-{time.time_ns()}")
            futures[future.key] = (future, spec)
        for future in as_completed([f for f, _ in futures.values()]):
            spec = futures[future.key][1]
            try:
                result = future.result()
            except Exception as error:  # noqa: BLE001
                handle_error(spec, error)
                continue
            handle_result(spec, result)
    except BaseException:
        client.cancel([f for f, _ in futures.values()], force=True)
        raise


def prepare_out(out: str | os.PathLike) -> Path:
    """``out`` as a directory (created); ``ScenarioError`` when it is a file or cannot be made."""
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise ScenarioError(f"--out '{path}' is a file, not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ScenarioError(f"--out '{path}': cannot create the directory ({error.strerror or error})") from None
    return path


def run_sweep(
    experiment: str,
    n_trials: int | None = None,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    out: str | os.PathLike | None = None,
    seed: int = 0,
    specs: Sequence | None = None,
    trial_function: TrialFunction | None = None,
    plots: bool = True,
    log: Callable[[str], None] | None = None,
    progress: bool = True,
    progress_stream=None,
    on_result: Callable[[dict, int, int], None] | None = None,
) -> dict:
    """Run (or resume) a sweep; write ``OUT/trials.csv``, ``OUT/metrics.json`` and the figure.

    ``specs`` (default: ``drawer_v_specs(n_trials, seed)`` / ``mug_specs(n_trials, seed)``, all
    that they return) and ``trial_function`` (default: ``trial.run_trial``; it must be picklable,
    i.e. a module-level function, for the worker processes) can be injected. ``on_result(row, done,
    total)`` is called in the main process after each row is on disk; an exception it raises stops
    the sweep like Ctrl-C does. Returns the report of ``metrics.json`` plus ``out``, ``csv``,
    ``plots``, ``errors`` (trials that raised: ``[{trial_id, error}]``), ``ran`` (trials run now),
    ``resumed`` (trials found in the CSV) and ``complete``. Raises ``ScenarioError`` on bad input,
    ``KeyboardInterrupt`` when interrupted (the finished trials are in the CSV).
    """
    if experiment not in EXPERIMENTS:
        raise ScenarioError(f"unknown experiment '{experiment}' (experiments: {', '.join(EXPERIMENTS)})")
    if n_trials is None:
        n_trials = DEFAULT_TRIALS[experiment]
    if int(n_trials) < 1:
        raise ScenarioError(f"--trials must be >= 1, got {n_trials}")
    if int(workers) < 1:
        raise ScenarioError(f"--workers must be >= 1, got {workers}")
    emit = log or (lambda message: print(message, file=sys.stderr, flush=True))
    out_dir = prepare_out(default_out(experiment) if out is None else out)
    client = _connect_dask(scheduler) if scheduler is not None else None  # fail before any work
    try:
        return _run_sweep(experiment, int(n_trials), int(workers), client, scheduler, out_dir, seed, specs, trial_function,
                          plots, emit, progress, progress_stream, on_result)
    finally:
        if client is not None:
            client.close()


def _run_sweep(experiment, n_trials, workers, client, scheduler, out_dir, seed, specs, trial_function, plots, emit, progress,
               progress_stream, on_result) -> dict:
    if specs is None:
        specs = default_specs(experiment, n_trials, seed)
    specs = list(specs)
    ids = [spec.trial_id for spec in specs]
    duplicates = sorted(i for i, count in Counter(ids).items() if count > 1)
    if duplicates:
        raise ValueError(f"duplicated trial ids in the spec list: {', '.join(duplicates[:5])}")
    if trial_function is None:
        trial_function = default_trial_function()

    trial_log = TrialLog(out_dir / CSV_NAME, log=emit)
    for row in trial_log.rows:
        if row.get("experiment") and row["experiment"] != experiment:
            raise ScenarioError(f"{trial_log.path} holds '{row['experiment']}' trials, not '{experiment}'; use another --out")
        if row.get("sweep_seed", "") != "" and row["sweep_seed"] != str(seed):
            raise ScenarioError(f"{trial_log.path} was recorded with --seed {row['sweep_seed']}, not {seed}; "
                                f"use the same seed to resume or another --out")
    recorded = trial_log.recorded_ids
    wanted = set(ids)
    if recorded - wanted:
        emit(f"note: {len(recorded - wanted)} rows of {trial_log.path} are not trials of this sweep's spec list "
             f"(another --trials, or changed specs); they stay in the file but out of the metrics")
    pending = [spec for spec in specs if spec.trial_id not in recorded]
    resumed = len(specs) - len(pending)
    where = f"dask scheduler {scheduler}" if scheduler else f"{workers} local worker process{'es' if workers > 1 else ''}"
    emit(f"sweep {experiment}: {len(specs)} trials (seed {seed}), {resumed} already in {trial_log.path}, "
         f"{len(pending)} to run on {where}")

    bar = Progress(len(specs), resumed, stream=progress_stream, enabled=progress)
    errors: list[dict] = []
    ran = 0

    def handle_result(spec, result):
        nonlocal ran
        try:
            row = complete_row(result, spec, seed)
        except (TypeError, ValueError) as error:
            handle_error(spec, error)
            return
        trial_log.append(row)
        ran += 1
        bar.update(row)
        if on_result is not None:
            on_result(row, bar.done, bar.total)

    def handle_error(spec, error):
        message = f"{type(error).__name__}: {error}"
        errors.append({"trial_id": spec.trial_id, "error": message})
        bar.update(None)
        bar.message(f"trial {spec.trial_id} raised {message}; not recorded (a rerun retries it)")

    try:
        with _SigtermAsInterrupt():
            if pending:
                if client is not None:
                    _run_dask(pending, trial_function, client, handle_result, handle_error, bar.message)
                else:
                    _run_local(pending, trial_function, workers, handle_result, handle_error, bar.message)
    except KeyboardInterrupt:
        bar.close()
        emit(f"interrupted: {len(wanted & trial_log.recorded_ids)} of {len(specs)} trials are in {trial_log.path}; "
             f"rerun the same command to run the rest")
        raise
    bar.close()

    recorded_rows = [row for row in trial_log.rows if row["trial_id"] in wanted]
    rows = valid_rows(recorded_rows)
    report = {"experiment": experiment, "seed": seed}
    report.update(metrics_report(experiment, rows))
    report["invalid"] = len(recorded_rows) - len(rows)
    report.update({
        "specs": len(specs),
        "ran": ran,
        "resumed": resumed,
        "ignored_rows": len(trial_log.rows) - len(recorded_rows),
        "errors": errors,
        "complete": len(recorded_rows) == len(specs),
        "out": str(out_dir),
        "csv": str(trial_log.path),
        "plots": [],
    })
    if plots and rows:
        report["plots"] = write_plots(experiment, rows, out_dir, log=emit)
    metrics_path = out_dir / METRICS_NAME
    tmp = metrics_path.with_name(metrics_path.name + ".tmp")
    tmp.write_text(json.dumps(report, indent=2) + "\n")
    os.replace(tmp, metrics_path)
    report["metrics"] = str(metrics_path)
    return report


# --------------------------------------------------------------------------------------------
# plots


def _figure(width: float, height: float, ncols: int, projection: str | None = None):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(1, ncols, i + 1, projection=projection) for i in range(ncols)]
    return fig, axes


def write_plots(experiment: str, rows: Sequence[dict], out_dir: Path, log: Callable[[str], None] | None = None) -> list[str]:
    """The experiment's figure in ``out_dir``; ``[]`` (and a log line) without matplotlib."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        if log:
            log("matplotlib is not installed: no plots (pip install 'sct-drake[plots]')")
        return []
    path = Path(out_dir) / PLOT_NAMES[experiment]
    if experiment == "drawer-v":
        plot_fig8(rows, path)
    else:
        plot_fig9(rows, path)
    return [str(path)]


def _grid_key(value) -> float | None:
    x = _float(value)
    return None if x is None else round(x, 6)


def plot_fig8(rows: Sequence[dict], path: Path) -> Path:
    """Fig. 8-like heatmaps over the (y, z) cells, aggregated over x."""
    import numpy as np

    cells: dict[tuple, list[dict]] = {}
    for row in rows:
        y, z = _grid_key(row.get("cell_y")), _grid_key(row.get("cell_z"))
        if y is None or z is None:
            continue
        cells.setdefault((y, z), []).append(row)
    ys = sorted({y for y, _ in cells})
    zs = sorted({z for _, z in cells})
    success = np.full((len(zs), len(ys)), np.nan)
    correct = np.full((len(zs), len(ys)), np.nan)
    labels = {}
    for (y, z), group in cells.items():
        i, j = zs.index(z), ys.index(y)
        m = compute_metrics(group)
        success[i, j] = 100.0 * (1.0 - m["failure_share"])
        correct[i, j] = 100.0 * m["accuracy"]
        labels[i, j] = (m["trials"], m["fp"], m["fn"])
    xs = sorted({x for x in (_grid_key(row.get("cell_x")) for row in rows) if x is not None})
    fig, (left, right) = _figure(max(8.0, 1.1 * len(ys) * 2 + 3), max(4.0, 0.55 * len(zs) + 2), 2)
    for ax, data, title, cmap in (
        (left, success, "A. ground truth: task success (%)", "RdYlGn"),
        (right, correct, "C. prediction correct (%)", "viridis"),
    ):
        image = ax.imshow(data, origin="lower", cmap=cmap, vmin=0, vmax=100, aspect="auto")
        fig.colorbar(image, ax=ax, shrink=0.9)
        ax.set_xticks(range(len(ys)), [f"{y:.2f}" for y in ys])
        ax.set_yticks(range(len(zs)), [f"{z:.2f}" for z in zs])
        ax.set_xlabel("bar y (m)")
        ax.set_ylabel("bar z (m)")
        ax.set_title(title)
    for (i, j), (n, fp, fn) in labels.items():
        left.text(j, i, str(n), ha="center", va="center", fontsize=8, color="white" if not 15 <= success[i, j] <= 85 else "black")
        right.text(j, i, f"{correct[i, j]:.0f}\nFP{fp} FN{fn}", ha="center", va="center", fontsize=6.5,
                   color="white" if correct[i, j] < 60 else "black")
    m = compute_metrics(rows)
    agg = ", ".join(f"{x:g}" for x in xs) if xs else "-"
    fig.suptitle(f"Drawer-V sweep: {m['trials']} trials ({m['failed']} failed), aggregated over x = {agg} m; "
                 f"accuracy {_fmt(m['accuracy'])} recall {_fmt(m['recall'])} precision {_fmt(m['precision'])}", fontsize=9)
    fig.savefig(path, dpi=120)
    return path


def _fmt(x) -> str:
    return "-" if x is None else f"{x:.2f}"


def plot_fig9(rows: Sequence[dict], path: Path) -> Path:
    """Fig. 9-like scatter: activation offsets, marker = prediction, colour = ground truth.

    A 3D scatter when the offsets vary along all three axes, otherwise a 2D one over the two axes
    along which they vary most. Points that coincide are spread sideways a little so that none
    hides another.
    """
    import numpy as np
    from matplotlib.lines import Line2D

    names = ("dx", "dy", "dz")
    offsets = np.array([[np.nan if _float(row.get(f"activation_{n}")) is None else _float(row.get(f"activation_{n}")) for n in names]
                        for row in rows], dtype=float).reshape(len(rows), 3)
    spread = np.nan_to_num(np.nanstd(np.where(np.isnan(offsets).all(axis=0), 0.0, offsets), axis=0), nan=0.0) if len(rows) else np.zeros(3)
    if (spread > 1e-9).sum() == 3:
        axes_used = [0, 1, 2]
    elif (~np.isnan(offsets).all(axis=0)).sum() >= 2:
        axes_used = sorted(np.argsort(-spread, kind="stable")[:2])
    else:
        axes_used = []
    if axes_used:
        points = np.nan_to_num(offsets[:, axes_used]) * 100.0  # cm
        labels = [f"activation offset {names[i]} (cm)" for i in axes_used]
    else:  # no offsets recorded: the trials in order
        points = np.column_stack([np.arange(len(rows), dtype=float), np.zeros(len(rows))])
        labels = ["trial", ""]
    three_d = points.shape[1] == 3
    starts = sorted({str(row.get("start", "") or "-") for row in rows})
    fig, axes = _figure(4.8 * len(starts) + 0.8, 4.8, len(starts), projection="3d" if three_d else None)
    delta = 0.04 * (float(np.ptp(points[:, 0])) or 1.0) if len(rows) else 0.0
    for ax, start in zip(axes, starts):
        index = [k for k, row in enumerate(rows) if str(row.get("start", "") or "-") == start]
        groups: dict[tuple, list[int]] = {}
        for k in index:
            groups.setdefault(tuple(np.round(points[k], 6)), []).append(k)
        for members in groups.values():
            for j, k in enumerate(members):
                p = points[k].copy()
                p[0] += (j - (len(members) - 1) / 2) * delta
                failed = parse_bool(rows[k].get("failed"))
                predicted = parse_bool(rows[k].get("predicted_fail"))
                color = "tab:red" if failed else "tab:green"
                if predicted:
                    ax.scatter(*p, marker="x", s=60, color=color, linewidths=1.8)
                else:
                    ax.scatter(*p, marker="o", s=60, facecolors="none", edgecolors=color, linewidths=1.8)
        m = compute_metrics([rows[k] for k in index])
        ax.set_title(f"start '{start}': {m['trials']} trials, {m['failed']} failed\n"
                     f"acc {_fmt(m['accuracy'])} recall {_fmt(m['recall'])} prec {_fmt(m['precision'])}", fontsize=9)
        ax.set_xlabel(labels[0], fontsize=8)
        ax.set_ylabel(labels[1], fontsize=8)
        if three_d:
            ax.set_zlabel(labels[2], fontsize=8)
            ax.view_init(elev=25, azim=-60)
        else:
            ax.grid(True, alpha=0.3)
            ax.set_aspect("equal", adjustable="datalim")
    handles = [
        Line2D([], [], ls="", marker="o", mfc="none", mec="tab:green", label="success, predicted success (TN)"),
        Line2D([], [], ls="", marker="o", mfc="none", mec="tab:red", label="failure, predicted success (FN)"),
        Line2D([], [], ls="", marker="x", color="tab:green", label="success, predicted failure (FP)"),
        Line2D([], [], ls="", marker="x", color="tab:red", label="failure, predicted failure (TP)"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncols=2, fontsize=8)
    fig.suptitle("Mug: ground truth (colour) vs prediction (marker) by EE activation position", fontsize=10)
    fig.savefig(path, dpi=120)
    return path
