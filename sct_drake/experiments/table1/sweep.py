"""``sct-drake sweep``: the activation sweeps of the paper (sec. VI-A, VI-B; Table I, Fig. 8, Fig. 9).

One *trial* is one call of :func:`sct_drake.experiments.table1.trial.run_trial` (the A1-A2 prediction and its
closed-loop ground truth, one CSV row); ``drawer-v`` (Fig. 8) and ``mug`` (Fig. 9) are the sweeps.
This module is the orchestration (:func:`run_sweep`); the jobs are :mod:`~sct_drake.experiments.runner`,
:mod:`~sct_drake.experiments.table1.trial_log`, :mod:`~sct_drake.experiments.outdir`,
:mod:`~sct_drake.experiments.table1.metrics` and :mod:`~sct_drake.experiments.table1.figures`, whose main names are
re-exported here. Outputs, resuming and errors: docs/design-notes.md.
"""

from __future__ import annotations

import functools
import json
import os
import sys
from collections import Counter
from pathlib import Path
from typing import Callable, Sequence

from sct_drake.apps.arguments import check_output_directory
from sct_drake.errors import OptionError, OutputError
from sct_drake.experiments.outdir import OutLock, cached_specs
from sct_drake.experiments.runner import MAX_POOL_RESTARTS, Progress, SigtermAsInterrupt, connect_dask, parse_scheduler_address, run_dask, run_local  # noqa: F401 (re-exported)
from sct_drake.experiments.table1.figures import PLOT_NAMES, plot_fig8, plot_fig9, write_plots  # noqa: F401 (re-exported)
from sct_drake.experiments.table1.metrics import PAPER_TABLE_I, compute_metrics, format_metrics, metrics_report, valid_rows  # noqa: F401 (re-exported)
from sct_drake.experiments.table1.trial_log import REQUIRED_FIELDS, TrialLog, complete_row, parse_bool  # noqa: F401 (re-exported)

EXPERIMENTS = ("drawer-v", "mug")
DEFAULT_TRIALS = {"drawer-v": 400, "mug": 20}
CSV_NAME = "trials.csv"
METRICS_NAME = "metrics.json"

TrialFunction = Callable[[object], dict]


def default_out(experiment: str, scenario: str | None = None, mismatch=None, driver: str = "automaton") -> Path:
    """``results/<experiment>/`` (or ``results/<experiment>-<scenario>/`` on another scenario;
    ``-mismatch-<level>`` with a mismatch other than none, ``-user`` with the user as driver),
    relative to the working directory."""
    name = experiment if scenario is None else f"{experiment}-{Path(scenario).stem}"
    if mismatch is not None and mismatch.level != "none":
        name += f"-mismatch-{mismatch.level}"
    if driver != "automaton":
        name += f"-{driver}"
    return Path("results") / name


def default_specs(experiment: str, n_trials: int, seed: int, progress=None, scenario: str | None = None) -> list:
    """The spec list of an experiment: ``drawer_v_specs`` or ``mug_specs`` of the trial module,
    on ``scenario`` (default: the experiment's, ``trial.EXPERIMENT_SCENARIOS``; another robot's
    scenario of the same task runs the experiment on that robot) (``progress(done, total, what)``
    while the drawer-v cells are probed)."""
    from sct_drake.experiments.table1 import trial

    scenario = scenario or trial.EXPERIMENT_SCENARIOS[experiment]
    if experiment == "drawer-v":
        return list(trial.drawer_v_specs(n_trials, seed, scenario=scenario, progress=progress))
    if experiment == "mug":
        return list(trial.reachable_mug_specs(n_trials, seed, scenario=scenario, progress=progress))
    raise OptionError(f"unknown experiment '{experiment}' (experiments: {', '.join(EXPERIMENTS)})")


def default_trial_function(mismatch=None, driver: str = "automaton") -> TrialFunction:
    """``trial.run_trial``, with the world's ``mismatch`` and the ground truth's ``driver`` when
    given (a ``functools.partial``: picklable for the worker processes)."""
    from sct_drake.experiments.table1.trial import run_trial
    from sct_drake.scene.mismatch import Mismatch

    if (mismatch is None or mismatch == Mismatch()) and driver == "automaton":
        return run_trial
    return functools.partial(run_trial, mismatch=mismatch, driver=driver)


def prepare_out(out: str | os.PathLike) -> Path:
    """``out`` as a directory (created); ``OptionError`` when it is a file, cannot be made or is not writable."""
    return check_output_directory(out, "--out")


def _refuse_unwritable_outputs(out_dir: Path, experiment: str) -> None:
    """``OptionError`` now, not after the trials, when a file the sweep writes at its end cannot be written."""
    for name in (METRICS_NAME, PLOT_NAMES[experiment]):
        path = out_dir / name
        if path.exists() and not path.is_file():
            raise OptionError(f"{path} is not a file (a directory?); the sweep writes it at the end: use another --out")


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
    scenario: str | None = None,
    mismatch=None,
    driver: str = "automaton",
) -> dict:
    """Run (or resume) a sweep; write ``OUT/trials.csv``, ``OUT/metrics.json`` and the figure.

    ``specs`` (default: ``drawer_v_specs(n_trials, seed)`` / ``mug_specs(n_trials, seed)``, all
    that they return) and ``trial_function`` (default: ``trial.run_trial``; it must be picklable,
    i.e. a module-level function, for the worker processes) can be injected. ``on_result(row, done,
    total)`` is called in the main process after each row is on disk; an exception it raises stops
    the sweep like Ctrl-C does. Returns the report of ``metrics.json`` plus ``out``, ``csv``,
    ``plots``, ``errors`` (trials that raised: ``[{trial_id, error}]``), ``ran`` (trials run now),
    ``scenario``: run the experiment on another scenario of its task (another robot), e.g.
    ``drawer_v_jaco2``; its default output folder is ``results/<experiment>-<scenario>``.
    ``resumed`` (trials found in the CSV) and ``complete``. ``mismatch`` (a
    ``scene.mismatch.Mismatch``; default none) is the ground truth's world, ``driver`` who drives it
    (``trial.DRIVERS``); the report then also holds ``mismatch`` (the level, its values and
    draws), ``driver``, ``intervals`` (Wilson 95 % of accuracy, recall, precision) and ``kinematic``
    (the kinematic-only predictor's metrics and intervals on the same trials). Raises ``OptionError`` on bad input,
    ``KeyboardInterrupt`` when interrupted (the finished trials are in the CSV).
    """
    if experiment not in EXPERIMENTS:
        raise OptionError(f"unknown experiment '{experiment}' (experiments: {', '.join(EXPERIMENTS)})")
    if n_trials is None:
        n_trials = DEFAULT_TRIALS[experiment]
    if int(n_trials) < 1:
        raise OptionError(f"--trials must be >= 1, got {n_trials}")
    if int(workers) < 1:
        raise OptionError(f"--workers must be >= 1, got {workers}")
    if int(seed) < 0:  # numpy's seed sequences take no negative entropy
        raise OptionError(f"--seed must be >= 0, got {seed}")
    emit = log or (lambda message: print(message, file=sys.stderr, flush=True))
    if scheduler is not None:
        parse_scheduler_address(scheduler)  # a malformed address is refused before --out is touched
    if scenario is not None:
        from sct_drake.scene.scenario import scenario_path

        scenario_path(scenario)  # an unknown scenario is refused before any work
    from sct_drake.experiments.table1.trial import DRIVERS
    from sct_drake.scene.mismatch import Mismatch

    if driver not in DRIVERS:
        raise OptionError(f"--driver must be one of {', '.join(DRIVERS)}, got '{driver}'")
    mismatch = mismatch or Mismatch()
    out_dir = prepare_out(default_out(experiment, scenario, mismatch, driver) if out is None else out)
    _refuse_unwritable_outputs(out_dir, experiment)
    with OutLock(out_dir):  # one sweep at a time in out_dir; refused at once, before any work
        client = connect_dask(scheduler, log=emit) if scheduler is not None else None  # fail before any work
        try:
            return _run_sweep(
                experiment,
                int(n_trials),
                int(workers),
                client,
                scheduler,
                out_dir,
                seed,
                specs,
                trial_function,
                plots,
                emit,
                progress,
                progress_stream,
                on_result,
                scenario,
                mismatch,
                driver,
            )
        finally:
            if client is not None:
                client.close()


def _run_sweep(
    experiment,
    n_trials,
    workers,
    client,
    scheduler,
    out_dir,
    seed,
    specs,
    trial_function,
    plots,
    emit,
    progress,
    progress_stream,
    on_result,
    scenario=None,
    mismatch=None,
    driver="automaton",
) -> dict:
    from sct_drake.experiments.table1.metrics import kinematic_rows, metric_intervals
    from sct_drake.scene.mismatch import described

    trial_log = TrialLog(out_dir / CSV_NAME, log=emit)
    trial_log.refuse_other_sweep(experiment, seed, mismatch=mismatch.level, driver=driver)  # before the specs, which may take a while to draw
    if specs is None:  # drawn once, then read from out_dir's cache
        specs = cached_specs(out_dir, experiment, n_trials, seed, default_specs, emit, stream=progress_stream, progress=progress, scenario=scenario)
    specs = list(specs)
    ids = [spec.trial_id for spec in specs]
    duplicates = sorted(i for i, count in Counter(ids).items() if count > 1)
    if duplicates:
        raise ValueError(f"duplicated trial ids in the spec list: {', '.join(duplicates[:5])}")
    if trial_function is None:
        plain = mismatch == type(mismatch)() and driver == "automaton"
        trial_function = default_trial_function() if plain else default_trial_function(mismatch, driver)

    recorded = trial_log.recorded_ids
    wanted = set(ids)
    if recorded - wanted:
        emit(
            f"note: {len(recorded - wanted)} rows of {trial_log.path} are not trials of this sweep's spec list "
            f"(another --trials, or changed specs); they stay in the file but out of the metrics"
        )
    pending = [spec for spec in specs if spec.trial_id not in recorded]
    resumed = len(specs) - len(pending)
    where = f"dask scheduler {scheduler}" if scheduler else f"{workers} local worker process{'es' if workers > 1 else ''}"
    world = "" if mismatch.level == "none" and driver == "automaton" else f", mismatch {mismatch.level}, driver {driver}"
    emit(f"sweep {experiment}: {len(specs)} trials (seed {seed}{world}), {resumed} already in {trial_log.path}, {len(pending)} to run on {where}")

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
        with SigtermAsInterrupt():
            if pending:
                if client is not None:
                    run_dask(pending, trial_function, client, handle_result, handle_error, bar.message)
                else:
                    run_local(pending, trial_function, workers, handle_result, handle_error, bar.message)
    except KeyboardInterrupt:
        bar.close()
        emit(
            f"interrupted: {len(wanted & trial_log.recorded_ids)} of {len(specs)} trials are in {trial_log.path}; "
            f"rerun the same command to run the rest"
        )
        raise
    bar.close()

    recorded_rows = [row for row in trial_log.rows if row["trial_id"] in wanted]
    rows = valid_rows(recorded_rows)
    report = {"experiment": experiment, "seed": seed}
    report.update(metrics_report(experiment, rows))
    report["invalid"] = len(recorded_rows) - len(rows)
    report["mismatch"] = described(mismatch)
    report["driver"] = driver
    report["intervals"] = metric_intervals(report)
    kinematic = kinematic_rows(rows)
    report["kinematic"] = dict(compute_metrics(kinematic), intervals=metric_intervals(compute_metrics(kinematic)))
    report.update(
        {
            "specs": len(specs),
            "ran": ran,
            "resumed": resumed,
            "ignored_rows": len(trial_log.rows) - len(recorded_rows),
            "errors": errors,
            "complete": len(recorded_rows) == len(specs),
            "out": str(out_dir),
            "csv": str(trial_log.path),
            "plots": [],
        }
    )
    metrics_path = out_dir / METRICS_NAME
    kept = f"the {len(recorded_rows)} rows are kept in {trial_log.path}; rerun the same command to write it"
    _write_metrics(metrics_path, report, kept)  # before the figure: a full disk costs the figure, not the numbers
    if plots and rows:
        plot = out_dir / PLOT_NAMES[experiment]
        try:
            report["plots"] = write_plots(experiment, rows, out_dir, log=emit)
        except OSError as error:
            raise OutputError(f"cannot write the figure {plot}: {error.strerror or error} ({kept}; {metrics_path} is written)") from None
        if report["plots"]:
            _write_metrics(metrics_path, report, kept)  # with the figure's path
    report["metrics"] = str(metrics_path)
    return report


def _write_metrics(path: Path, report: dict, kept: str) -> None:
    """``report`` as JSON into ``path``, atomically; :class:`OutputError` naming it when it
    cannot be written (``kept``: where the rows are, for the message)."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(json.dumps(report, indent=2) + "\n")
        os.replace(tmp, path)
    except OSError as error:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
        raise OutputError(f"cannot write {path}: {error.strerror or error} ({kept})") from None
