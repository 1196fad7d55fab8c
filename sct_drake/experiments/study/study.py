"""``sct-drake study``: what shared control buys a user with impaired input.

Run: ``sct-drake study [--tasks ...] [--starts 18] [--users 1] [--impairment none moderate severe
...] [--workers K] [--scheduler ADDR] [--out DIR] [--seed 0] [--time-limit 40] [--json]``. Every
combination of task, start (``--starts`` feasible and as many infeasible, :mod:`.starts`), user,
impairment level and condition is one trial (:mod:`.trial`); a deterministic level gets one user.
Trials run on the sweep runner (Dask) into ``OUT/trials.csv`` (resumable); the statistics
(:mod:`.stats`, :mod:`.paired`) go to ``OUT/study.json`` with four figures. Details: docs/design-notes.md.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from sct_drake.apps import arguments
from sct_drake.errors import OptionError
from sct_drake.experiments.study.starts import draw_starts
from sct_drake.experiments.study.trial import CONDITIONS, DEFAULT_TIME_LIMIT_S, StudySpec
from sct_drake.systems.impairment_models import COMBINED, LEVELS, types_on

TASK_KEYS = ("mug", "container", "drawer_h")
LEVEL_NAMES = tuple(LEVELS)
STARTS_NAME, CSV_NAME, REPORT_NAME = "starts.json", "trials.csv", "study.json"


def deterministic(level: str) -> bool:
    """Whether the user model of ``level`` draws no random number (replicate users would be copies)."""
    return not types_on(LEVELS[level]) or set(types_on(LEVELS[level])) <= {"range", "delay", "fatigue"}


def cached_starts(out_dir: Path, tasks: list[str], n: int, seed: int, log) -> dict:
    """``{task: starts}``, from ``OUT/starts.json`` when it holds this seed's and count's."""
    path = out_dir / STARTS_NAME
    cache = json.loads(path.read_text()) if path.exists() else {}
    if cache and (cache.get("seed") != seed or cache.get("starts") != n):
        raise OptionError(f"{path} holds starts of --seed {cache.get('seed')} --starts {cache.get('starts')}; use the same or another --out")
    cache.setdefault("tasks", {})
    for task in tasks:
        if task not in cache["tasks"]:
            log(f"study: drawing the starts of {task} (bench draws, A1-A2 on each)")
            cache["tasks"][task] = draw_starts(task, n, seed, log)
            cache.update(seed=seed, starts=n)
            tmp = path.with_name(path.name + ".tmp")
            tmp.write_text(json.dumps(cache, indent=1))
            os.replace(tmp, path)
    return {task: cache["tasks"][task] for task in tasks}


def user_seed(seed: int, task: str, start: str, user: int) -> int:
    kind, index = start.rsplit("_", 1)
    entropy = [int(seed), TASK_KEYS.index(task), int(kind == "feasible"), int(index), int(user)]
    return int(np.random.SeedSequence(entropy).generate_state(1)[0])


def study_specs(starts: dict, users: int, levels: list[str], seed: int, time_limit_s: float) -> list[StudySpec]:
    from sct_drake.experiments.table2.bench import TASKS

    specs = []
    for task, task_starts in starts.items():
        for start in task_starts:
            for user in range(users):
                for level in levels:
                    if user > 0 and deterministic(level):  # no copies of a deterministic user
                        continue
                    for condition in CONDITIONS:
                        specs.append(
                            StudySpec(
                                f"{task}_{start['start']}_u{user}_{level}_{condition}",
                                task,
                                TASKS[task].scenario,
                                start["start"],
                                start["feasible"],
                                tuple(start["q_arm"]),
                                condition,
                                level,
                                user_seed(seed, task, start["start"], user),
                                user,
                                time_limit_s,
                                float(start.get("check_latency_s", 0.0)),
                            )
                        )
    # The k-th starts of every task and kind first: a run cut short holds whole starts of every task.
    specs.sort(key=lambda spec: int(spec.start.rsplit("_", 1)[1]))
    return specs


def run_study(
    *,
    tasks=None,
    starts: int = 18,
    users: int = 1,
    levels=None,
    workers: int = 1,
    scheduler: str | None = None,
    out="results/study",
    seed: int = 0,
    time_limit_s: float = DEFAULT_TIME_LIMIT_S,
    log=None,
    progress: bool = True,
    trial_function=None,
    figures: bool = True,
) -> dict:
    """Run (or resume) the study (docs/design-notes.md); returns the report of ``OUT/study.json``."""
    from sct_drake.experiments.outdir import OutLock
    from sct_drake.experiments.runner import Progress, SigtermAsInterrupt, connect_dask, run_dask, run_local
    from sct_drake.experiments.study.ablation_figure import write_ablation_figure
    from sct_drake.experiments.study.stats import format_summary, summarize_study, write_figures
    from sct_drake.experiments.study.trial import run_study_trial
    from sct_drake.experiments.table1.trial_log import TrialLog, complete_row

    emit = log or (lambda message: print(message, file=sys.stderr, flush=True))
    tasks, levels = list(dict.fromkeys(tasks or TASK_KEYS)), list(dict.fromkeys(levels or COMBINED))
    for value, name in ((starts, "--starts"), (users, "--users"), (workers, "--workers")):
        if int(value) < 1:
            raise OptionError(f"{name} must be >= 1, got {value}")
    for task in tasks:
        if task not in TASK_KEYS:
            raise OptionError(f"unknown task '{task}' (tasks: {', '.join(TASK_KEYS)})")
    for level in levels:
        if level not in LEVEL_NAMES:
            raise OptionError(f"unknown impairment '{level}' (levels: {', '.join(LEVEL_NAMES)})")
    if not time_limit_s > 0:
        raise OptionError(f"--time-limit must be > 0, got {time_limit_s}")
    out_dir = arguments.check_output_directory(out, "--out")
    with OutLock(out_dir):
        client = connect_dask(scheduler) if scheduler else None
        try:
            trial_log = TrialLog(out_dir / CSV_NAME, log=emit)
            trial_log.refuse_other_sweep("study", seed)
            specs = study_specs(cached_starts(out_dir, tasks, int(starts), int(seed), emit), int(users), levels, int(seed), float(time_limit_s))
            pending = [spec for spec in specs if spec.trial_id not in trial_log.recorded_ids]
            where = f"dask scheduler {scheduler}" if scheduler else f"{workers} local worker process{'es' if workers > 1 else ''}"
            emit(f"study: {len(specs)} trials, {len(specs) - len(pending)} already in {trial_log.path}, {len(pending)} to run on {where}")
            bar = Progress(len(specs), len(specs) - len(pending), enabled=progress)
            errors, ran = [], []

            def handle_result(spec, result):
                trial_log.append(complete_row(result, spec, seed))
                ran.append(spec.trial_id)
                bar.update(trial_log.rows[-1])

            def handle_error(spec, error):
                errors.append({"trial_id": spec.trial_id, "error": f"{type(error).__name__}: {error}"})
                bar.update(None)
                bar.message(f"trial {spec.trial_id} raised {errors[-1]['error']}; not recorded (a rerun retries it)")

            function = trial_function or run_study_trial
            with SigtermAsInterrupt():
                if pending and client is not None:
                    run_dask(pending, function, client, handle_result, handle_error, bar.message)
                elif pending:
                    run_local(pending, function, int(workers), handle_result, handle_error, bar.message)
            bar.close()
        finally:
            if client is not None:
                client.close()
        wanted = {spec.trial_id for spec in specs}
        rows = [row for row in trial_log.rows if row["trial_id"] in wanted]
        report = summarize_study(rows, levels, int(seed)) | {
            "seed": seed,
            "specs": len(specs),
            "ran": len(ran),
            "complete": len(rows) == len(specs),
            "errors": errors,
            "tasks": tasks,
            "levels": levels,
            "starts": starts,
            "users": users,
            "time_limit_s": time_limit_s,
            "out": str(out_dir),
            "csv": str(trial_log.path),
        }
        report["figures"] = (
            [p for kind in ("feasible", "infeasible") for p in write_figures(report, out_dir, kind)] + write_ablation_figure(report, out_dir)
            if figures and rows
            else []
        )
        (out_dir / REPORT_NAME).write_text(json.dumps(report, indent=1) + "\n")
        report["table"] = format_summary(report)
        return report


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The options of ``sct-drake study`` (and of ``python -m sct_drake.experiments.study.study``)."""
    parser.add_argument("--tasks", nargs="+", choices=TASK_KEYS, default=list(TASK_KEYS), help="bench tasks (default: all)")
    parser.add_argument(
        "--starts", type=arguments.positive_int, default=18, help="feasible and as many infeasible starts per task (default: %(default)s)"
    )
    parser.add_argument(
        "--users",
        type=arguments.positive_int,
        default=1,
        help="simulated users (seeds) per start, one at a deterministic level (default: %(default)s)",
    )
    parser.add_argument(
        "--impairment",
        nargs="+",
        choices=LEVEL_NAMES,
        default=list(COMBINED),
        help="impairment levels: none, moderate, severe and the single-type <type>_moderate (default: the combined)",
    )
    parser.add_argument("--workers", type=arguments.positive_int, default=1, help="local worker processes (default: %(default)s)")
    parser.add_argument("--scheduler", type=arguments.nonempty, metavar="ADDRESS", help="run on this Dask distributed scheduler instead")
    parser.add_argument("--out", default="results/study", help="output directory, resumed if it holds a trials.csv (default: %(default)s)")
    parser.add_argument("--seed", type=arguments.seed, default=0, help="seed of the starts and the users (default: %(default)s)")
    parser.add_argument(
        "--time-limit", type=arguments.positive_seconds, default=DEFAULT_TIME_LIMIT_S, help="simulated s per trial (default: %(default)s)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument(
        "--figures-from",
        metavar="FILE.json",
        help="run no trials: draw the figures again from a study report (diagrams/figures/study_metrics.json) into --out",
    )
    parser.set_defaults(run=run)
    return parser


def run(args) -> int:
    if getattr(args, "figures_from", None):
        from sct_drake.experiments.study.ablation_figure import figures_from

        print("".join(f"figure: {p}\n" for p in figures_from(args.figures_from, args.out)), end="")
        return 0
    try:
        report = run_study(
            tasks=args.tasks,
            starts=args.starts,
            users=args.users,
            levels=args.impairment,
            workers=args.workers,
            scheduler=args.scheduler,
            out=args.out,
            seed=args.seed,
            time_limit_s=args.time_limit,
        )
    except KeyboardInterrupt:
        return 130
    table = report.pop("table")
    print(json.dumps(report) if args.json else table + f"\nrows: {report['csv']}" + "".join(f"; figure: {p}" for p in report["figures"]))
    return 1 if report["errors"] else 0


def main(argv=None) -> int:
    return arguments.module_main(add_arguments, "python -m sct_drake.experiments.study.study", __doc__, argv)


if __name__ == "__main__":
    raise SystemExit(main())
