"""``sct-drake bench``: the computation times of A1-B5 (Table II) beside the Drake baseline
(:mod:`sct_drake.experiments.table2.bench`), or with ``--suggest`` the fallback search on the bench's
infeasible starts (:mod:`sct_drake.experiments.beyond.suggest`)."""

from __future__ import annotations

import argparse
import json

from sct_drake.apps import arguments
from sct_drake.apps.output import log
from sct_drake.planning.refinement import RefinementSettings
from sct_drake.scene.scenario import scenario_path

# The tasks and default trials of sct_drake.experiments.table2.bench (TASKS, DEFAULT_TRIALS), kept here so
# that building the parser does not import the benchmark.
BENCH_TASKS = ("mug", "container", "drawer_h")
BENCH_DEFAULT_TRIALS = 20


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument(
        "--trials", type=arguments.trial_count, default=BENCH_DEFAULT_TRIALS, help="infeasible and feasible trials per task (default: %(default)s)"
    )
    parser.add_argument(
        "--tasks",
        nargs="+",
        choices=BENCH_TASKS,
        default=list(BENCH_TASKS),
        metavar="TASK",
        help=f"tasks to run ({', '.join(BENCH_TASKS)}; default: all)",
    )
    parser.add_argument("--seed", type=arguments.seed, default=0, help="seed of the draws and the refinement (default: %(default)s)")
    parser.add_argument(
        "--samples",
        type=arguments.positive_int,
        default=RefinementSettings.max_samples,
        help="roadmap samples of the refinement (default: %(default)s)",
    )
    parser.add_argument("--no-baseline", action="store_true", help="skip the Drake DiffIK + collision checker baseline")
    parser.add_argument(
        "--scenario-suffix",
        default="",
        metavar="SUFFIX",
        help="run the tasks on their scenarios with this suffix, e.g. _jaco2 for the JACO2 (mug_table_jaco2, ...)",
    )
    parser.add_argument(
        "--suggest",
        action="store_true",
        help="instead: the fallback search (check --suggest) on the infeasible "
        "starts, each suggestion simulated closed-loop (share suggested, share succeeded, search times)",
    )
    parser.add_argument(
        "--loop",
        nargs="*",
        metavar="SCENARIO",
        help="instead: what the closed loop costs above the physics, on these scenarios (default: the closed-loop ones): "
        "CPU per simulated second of the shared-control run and of the same plant driven by Drake's PidController alone",
    )
    parser.add_argument(
        "--controllers",
        action="store_true",
        help="instead: check's verdicts on the first --trials draws of each task's bench starts (on its scenario with --scenario-suffix, "
        "whose driver is a joint-velocity arm's, e.g. _jaco2_velocity) under the impedance controller and under differential IK",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.set_defaults(run=run)
    return parser


def run(args) -> int:
    from sct_drake.experiments.table2.bench import TASKS, format_table, run_bench

    for task in args.tasks:  # another robot's scenarios: an unknown one is refused before anything is printed
        scenario_path(TASKS[task].scenario + args.scenario_suffix)
    if args.loop is not None:  # the closed loop against the plant alone
        from sct_drake.experiments.table2.loop import LOOP_SCENARIOS, loop_bench

        names = args.loop or list(LOOP_SCENARIOS)
        for name in names:
            scenario_path(name)  # an unknown one is refused before anything runs
        log(f"bench --loop: {', '.join(names)}")
        report = loop_bench(names, log=log)
        if args.json:
            print(json.dumps(report))
        else:
            print(f"{'scenario':<24} {'CPU s / sim s':>14} {'plant alone':>12} {'overhead':>9} {'+1 Python no-op':>16}")
            for name, row in report["loop"].items():
                print(
                    f"{name:<24} {row['cpu_s_per_sim_s']:>14.3f} {row['plant_only_cpu_s_per_sim_s']:>12.3f} {row['overhead_ratio']:>8.1f}x"
                    f" {row['python_floor_ratio']:>15.2f}x"
                )
            print(f"median overhead: {report['overhead_ratio_median']:.1f}x")
        return 0
    if args.controllers:  # the controller-path layer under two controllers, on the same starts
        from sct_drake.experiments.beyond.controllers import compare_controllers

        reports = [
            compare_controllers(task, TASKS[task].scenario + args.scenario_suffix, args.trials, seed=args.seed, log=log) for task in args.tasks
        ]
        if args.json:
            print(json.dumps({"controllers": reports}))
        else:
            for report in reports:
                print(
                    f"{report['task']} on {report['scenario']}: {report['starts']} starts; feasible under impedance "
                    f"{report['impedance']['feasible']}, under diff-IK {report['diff_ik']['feasible']}; agree on {report['agree']}"
                )
        return 0
    if args.suggest:  # the fallback search on the bench's infeasible starts
        from sct_drake.experiments.beyond.suggest import format_table as suggest_table
        from sct_drake.experiments.beyond.suggest import run_suggest_bench

        report = run_suggest_bench(args.trials, seed=args.seed, tasks=args.tasks, log=log)
        print(json.dumps(report) if args.json else suggest_table(report))
        return 0
    log(f"bench: {args.trials} infeasible + {args.trials} feasible trials per task, tasks {', '.join(args.tasks)}, seed {args.seed}")
    report = run_bench(
        args.trials,
        seed=args.seed,
        tasks=args.tasks,
        samples=args.samples,
        baseline=not args.no_baseline,
        log=log,
        scenario_suffix=args.scenario_suffix,
    )
    print(json.dumps(report) if args.json else format_table(report))
    return 0
