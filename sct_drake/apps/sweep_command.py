"""``sct-drake sweep``: the activation sweeps, prediction against ground truth (Table I, Fig. 8,
Fig. 9; :mod:`sct_drake.experiments.table1.sweep`)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from sct_drake.apps import arguments
from sct_drake.apps.output import log

# The experiments and default trials of sct_drake.experiments.table1.sweep (EXPERIMENTS, DEFAULT_TRIALS),
# kept here so that building the parser does not import the sweep.
SWEEP_EXPERIMENTS = ("drawer-v", "mug")
SWEEP_DEFAULT_TRIALS = {"drawer-v": 400, "mug": 20}


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("experiment", choices=SWEEP_EXPERIMENTS, help="drawer-v (sec. VI-A, Fig. 8) or mug (sec. VI-B, Fig. 9)")
    parser.add_argument(
        "--trials", type=arguments.trial_count, help="trials (default: " + ", ".join(f"{k} {v}" for k, v in SWEEP_DEFAULT_TRIALS.items()) + ")"
    )
    parser.add_argument("--workers", type=arguments.positive_int, default=1, help="local worker processes (default: %(default)s)")
    parser.add_argument(
        "--scheduler", type=arguments.nonempty, metavar="ADDRESS", help="run on this Dask distributed scheduler instead (needs sct-drake[dask])"
    )
    parser.add_argument("--out", help="output directory, resumed if it holds a trials.csv (default: results/<experiment>/)")
    parser.add_argument("--seed", type=arguments.seed, default=0, help="seed of the trial draws (default: %(default)s)")
    parser.add_argument(
        "--scenario",
        type=arguments.nonempty,
        help="run the experiment on another scenario of its task, e.g. another robot's (drawer_v_jaco2); "
        "default: drawer_v / mug_table; output default results/<experiment>-<scenario>/",
    )
    parser.add_argument(
        "--mismatch",
        type=mismatch_option,
        metavar="LEVEL|FILE",
        help="model mismatch of the ground truth's world only: none (default), moderate, severe, or a YAML file of a "
        "mismatch block overriding a level's parameters (sct_drake.scene.mismatch); the predictions are unchanged",
    )
    parser.add_argument(
        "--driver",
        choices=("automaton", "user"),
        default="automaton",
        help="who drives the ground truth: the Automaton (default) or the simulated goal-directed user without impairment",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument(
        "--figure-from",
        type=arguments.nonempty,
        metavar="FILE.csv",
        help="run no trials: draw the experiment's figure (Fig. 8 or Fig. 9) from the rows of FILE.csv, a trial log such as "
        "diagrams/figures/drawer_v_trials.csv, into --out (a directory, or a FILE.png)",
    )
    parser.set_defaults(run=run)
    return parser


def figure_from(experiment: str, csv_path: str, out: str | None) -> str:
    """The experiment's figure drawn from the trial log ``csv_path`` (no trial runs) into ``out``:
    a ``.png`` path, or a directory (default ``results/<experiment>/``) that gets the figure's name."""
    import csv

    from sct_drake.experiments.table1.figures import write_plots
    from sct_drake.experiments.table1.metrics import valid_rows

    source = Path(csv_path)
    try:
        with source.open(newline="") as file:
            rows = list(csv.DictReader(file))
    except OSError as error:
        raise arguments.OptionError(f"--figure-from {source}: cannot read it ({error.strerror or error})") from None
    kinds = {row.get("experiment") for row in rows}
    if not rows or kinds != {experiment}:
        raise arguments.OptionError(
            f"--figure-from {source}: not a {experiment} trial log (experiments: {', '.join(sorted(map(str, kinds))) or 'none'})"
        )
    target = Path(out) if out else Path("results") / experiment
    directory, name = (target.parent, target.name) if target.suffix == ".png" else (target, None)
    arguments.check_output_directory(directory, "--out")
    written = write_plots(experiment, valid_rows(rows), directory, log=log, name=name)
    if not written:
        raise arguments.OptionError("--figure-from needs matplotlib (pip install 'sct-drake[plots]')")
    return written[0]


def mismatch_option(text: str):
    """``--mismatch``: a level's name, or a YAML file holding a mismatch block (one-line errors)."""
    from sct_drake.errors import SctDrakeError, read_text_file
    from sct_drake.scene.mismatch import LEVELS, Mismatch, load_mismatch

    if text in LEVELS:
        return Mismatch(level=text)
    if not text.endswith((".yaml", ".yml")):
        raise argparse.ArgumentTypeError(f"unknown level '{text}' (levels: {', '.join(LEVELS)}; or a .yaml file of a mismatch block)")
    try:
        return load_mismatch(read_text_file(Path(text), what="mismatch block (YAML)"), source=text)
    except SctDrakeError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def run(args) -> int:
    if getattr(args, "figure_from", None):
        print(f"plot: {figure_from(args.experiment, args.figure_from, args.out)}")
        return 0
    from sct_drake.experiments.table1.metrics import format_metrics
    from sct_drake.experiments.table1.sweep import default_out, run_sweep

    trials = args.trials if args.trials is not None else SWEEP_DEFAULT_TRIALS[args.experiment]
    out = Path(args.out) if args.out else default_out(args.experiment, args.scenario, args.mismatch, args.driver)
    if args.scheduler and args.workers != 1:
        log(f"sweep: --workers {args.workers} is ignored with --scheduler (the cluster has its own workers)")
    try:
        report = run_sweep(
            args.experiment,
            trials,
            workers=args.workers,
            scheduler=args.scheduler,
            out=out,
            seed=args.seed,
            log=log,
            scenario=args.scenario,
            mismatch=args.mismatch,
            driver=args.driver,
        )
    except KeyboardInterrupt:
        return 130
    for error in report["errors"]:
        log(f"sweep: trial {error['trial_id']} failed to run: {error['error']}")
    if args.json:
        print(json.dumps(report))
    else:
        print(format_metrics(args.experiment, report))
        print(f"rows: {report['csv']}; metrics: {report['metrics']}" + "".join(f"; plot: {p}" for p in report["plots"]))
    if report["errors"]:
        log(f"sweep: {len(report['errors'])} trials raised and are not recorded; rerun the same command to retry them")
        return 1
    return 0
