"""``sct-drake suggest-bench``: the fallback search on the bench's infeasible starts.

For each bench task the bench's infeasible starts are collected; on each,
:func:`~sct_drake.planning.fallback.suggest_activation_pose` runs and a closed-loop simulation from
the suggestion decides success. The guided runs (:func:`run_guided_bench`, ``--guided``) instead run
each start with the state machine's guidance on: refusal, search, guidance, the check on arrival.
What is reported: docs/design-notes.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Callable

import numpy as np

from sct_drake.apps import arguments
from sct_drake.experiments.statistics import median
from sct_drake.experiments.table2.bench import TASKS, TaskBench, task_keys
from sct_drake.planning.fallback import DEFAULT_RADIUS_M, suggest_activation_pose
from sct_drake.planning.feasibility import check_feasibility
from sct_drake.scene.joysticks import AutomatonJoystick
from sct_drake.scene.scenario import Scenario, replace, with_state_machine

#: Simulated seconds a suggestion's run may take.
SIMULATION_TIME_LIMIT_S = 30.0
#: The floors the search must reach (shares).
FLOOR_SUGGESTED = 0.7
FLOOR_SUCCESS = 0.9
FLOOR_MEDIAN_S = 1.0


def _no_log(message: str) -> None:
    pass


def infeasible_starts(bench: TaskBench, trials: int, seed: int, *, max_draws: int = 2000):
    """The first ``trials`` draws of ``seed`` that A1-A2 refuses: [(draw, q_full, feasibility)]."""
    found = []
    for draw in bench.draws(seed):
        if len(found) >= trials or draw.index >= max_draws:
            break
        if draw.q_arm is None:
            continue
        q_full = bench.full_configuration(draw.q_arm)
        feasibility = check_feasibility(bench.planner.connector, bench.task, q_full)
        if not feasibility.feasible:
            found.append((draw, q_full, feasibility))
    return found


def started_at(scenario: Scenario, q_arm) -> Scenario:
    """``scenario`` with its start at arm configuration ``q_arm`` (the hand open and the objects
    where the scenario puts them, as at any start)."""
    robot = dataclasses.replace(scenario.robot, start_configuration=[float(v) for v in q_arm], start_pose=None)
    return replace(scenario, robot=robot)


def simulate_at(scenario: Scenario, task: str, q_arm, *, name: str = "", time_limit: float = SIMULATION_TIME_LIMIT_S, guidance: bool = False):
    """The closed-loop run (the Automaton, contact dynamics) of ``task`` in ``scenario`` started
    at arm configuration ``q_arm`` (:func:`started_at`), the task checked and activated there:
    the ``SimulationReport``. ``guidance``: the state machine's (a refusal's search and guidance)."""
    from sct_drake.apps.simulation import RunOptions, run_simulation

    started = with_state_machine(replace(started_at(scenario, q_arm), joystick=AutomatonJoystick(task=task)), guidance=guidance)
    return run_simulation(started, RunOptions(name=name, time_limit=time_limit))


def simulate_from(bench: TaskBench, q_arm, *, time_limit: float = SIMULATION_TIME_LIMIT_S, guidance: bool = False):
    """:func:`simulate_at` for the bench's task and scenario."""
    return simulate_at(bench.scenario, bench.task_id, q_arm, name=bench.spec.scenario, time_limit=time_limit, guidance=guidance)


def run_suggest_bench(
    trials: int = 20,
    *,
    seed: int = 0,
    tasks: list[str] | None = None,
    radius_m: float = DEFAULT_RADIUS_M,
    simulate: bool = True,
    log: Callable[[str], None] = _no_log,
) -> dict:
    """The measurement of docs/design-notes.md as a JSON dict."""
    keys = task_keys(trials, tasks)
    report: dict = {
        "tasks": {},
        "settings": {"trials": trials, "seed": seed, "radius_m": radius_m, "simulate": simulate, "simulation_time_limit_s": SIMULATION_TIME_LIMIT_S},
    }
    everything = []
    for key in keys:
        bench = TaskBench(TASKS[key])
        rows = []
        for draw, q_full, refused in infeasible_starts(bench, trials, seed):
            result = suggest_activation_pose(bench.planner.connector, bench.task, q_full, radius_m=radius_m, seed=seed)
            s = result.suggestion
            row = {
                "draw": draw.index,
                "refused": f"{refused.failed_step} {refused.reason.kind}",
                "suggested": s is not None,
                "search_time_s": result.time_s,
                "candidates": result.candidates,
                "full_checks": result.full_checks,
                "reason": result.reason,
                "budget_hit": result.budget_hit,
            }
            if s is not None:
                row.update(displacement_m=s.displacement_m, rotation_rad=s.rotation_rad, source=s.source)
                if simulate:
                    started = time.perf_counter()
                    sim = simulate_from(bench, np.array(s.q))
                    row.update(
                        simulated=True,
                        success=bool(sim.success),
                        activated=bool(sim.activated),
                        states=sim.states,
                        sim_wall_s=time.perf_counter() - started,
                    )
            rows.append(row)
            log(
                f"[{key}] draw {draw.index} ({row['refused']}): "
                + (
                    f"suggestion {s.displacement_m * 100:.0f} cm / {np.degrees(s.rotation_rad):.0f} deg ({s.source}) in {result.time_s:.2f} s"
                    + (f", simulation {'succeeded' if row['success'] else 'failed'} ({' > '.join(row['states'])})" if simulate else "")
                    if s is not None
                    else f"none in {result.time_s:.2f} s: {result.reason}"
                )
            )
        report["tasks"][key] = summary(rows)
        report["tasks"][key]["rows"] = rows
        everything += rows
    report["overall"] = summary(everything)
    return report


def summary(rows: list[dict]) -> dict:
    suggested = [r for r in rows if r["suggested"]]
    simulated = [r for r in suggested if r.get("simulated")]
    succeeded = [r for r in simulated if r["success"]]
    times = [r["search_time_s"] for r in rows]
    return {
        "starts": len(rows),
        "suggested": len(suggested),
        "suggested_share": len(suggested) / len(rows) if rows else None,
        "simulated": len(simulated),
        "simulated_success": len(succeeded),
        "success_share": len(succeeded) / len(simulated) if simulated else None,
        "search_time_s": {"median": median(times), "max": max(times) if times else None},
        "displacement_m_median": median([r["displacement_m"] for r in suggested]),
    }


def _share(value) -> str:
    return "-" if value is None else f"{value * 100:.0f}%"


def format_table(report: dict) -> str:
    lines = [
        "| task | infeasible starts | suggestion within 0.3 m | simulation from it succeeds | search time median / max (s) | median displacement (cm) |",
        "|---|---|---|---|---|---|",
    ]
    for key, cell in list(report["tasks"].items()) + [("all", report["overall"])]:
        label = TASKS[key].label if key in TASKS else "all"
        t = cell["search_time_s"]
        d = cell["displacement_m_median"]
        lines.append(
            f"| {label} | {cell['starts']} | {cell['suggested']} ({_share(cell['suggested_share'])}) | "
            f"{cell['simulated_success']}/{cell['simulated']} ({_share(cell['success_share'])}) | "
            f"{t['median']:.2f} / {t['max']:.2f} | {'-' if d is None else f'{d * 100:.0f}'} |"
        )
    return "\n".join(lines)


def guided_rounds(report) -> dict:
    """What a guided run (``simulate_at(..., guidance=True)``) did: ``rounds`` (guidances taken to
    their arrival), ``arrival_refusals`` (the checks after the first plan, the refusal, that
    refused again: with guidance those are the checks on arrival), ``activated``, ``success``."""
    plans = report.plan_results
    return {
        "rounds": report.states.count("guided"),
        "arrival_refusals": sum(not plan.feasible for plan in plans[1:]),
        "activated": bool(report.activated),
        "success": bool(report.success),
        "states": report.states,
        "sim_time_s": report.sim_time_s,
        "completed_at_s": report.details.get("completed_at_s"),
    }


def run_guided_bench(trials: int = 4, *, seed: int = 0, tasks: list[str] | None = None, log: Callable[[str], None] = _no_log) -> dict:
    """The guided runs of docs/design-notes.md as a JSON dict (per task and over all)."""
    keys = task_keys(trials, tasks)
    report: dict = {"tasks": {}, "settings": {"trials": trials, "seed": seed, "simulation_time_limit_s": SIMULATION_TIME_LIMIT_S}}
    everything = []
    for key in keys:
        bench = TaskBench(TASKS[key])
        connector = bench.planner.connector
        rows = []
        for draw, q_full, refused in infeasible_starts(bench, 4 * trials, seed):
            if len(rows) >= trials:
                break
            connector.set_configuration(q_full)
            if connector.check_configuration(draw.q_arm) is not None:
                continue  # a scenario may not start in collision
            started = time.perf_counter()
            row = {"draw": draw.index, "refused": f"{refused.failed_step} {refused.reason.kind}"}
            row.update(guided_rounds(simulate_from(bench, draw.q_arm, guidance=True)), wall_s=time.perf_counter() - started)
            rows.append(row)
            log(
                f"[{key}] draw {draw.index} ({row['refused']}): {row['rounds']} guidance(s), {row['arrival_refusals']} refusal(s) on "
                f"arrival; {'completed' if row['success'] else 'not completed'} ({' > '.join(row['states'])})"
            )
        report["tasks"][key] = guided_summary(rows) | {"rows": rows}
        everything += rows
    report["overall"] = guided_summary(everything)
    return report


def guided_summary(rows: list[dict]) -> dict:
    guided = [r for r in rows if r["rounds"] >= 1]
    return {
        "runs": len(rows),
        "guided": len(guided),
        "second_round": sum(r["arrival_refusals"] >= 1 for r in guided),
        "activated": sum(r["activated"] for r in rows),
        "success": sum(r["success"] for r in rows),
    }


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The options of ``python -m sct_drake.experiments.beyond.suggest`` (``sct-drake bench --suggest`` runs the search bench)."""
    parser.add_argument("--guided", action="store_true", help="the guided runs (module docstring) instead of the search bench")
    parser.add_argument(
        "--trials",
        type=arguments.trial_count,
        default=None,
        help="infeasible starts per task (default: 20 for the search bench, 4 for the guided runs)",
    )
    parser.add_argument("--seed", type=arguments.seed, default=0, help="seed of the bench's draws (default: %(default)s)")
    parser.add_argument("--tasks", nargs="+", choices=list(TASKS), help="bench tasks (default: all)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.set_defaults(run=run)
    return parser


def _to_stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def run(args) -> int:
    log = _to_stderr
    if args.guided:
        report = run_guided_bench(args.trials or 4, seed=args.seed, tasks=args.tasks, log=log)
        print(json.dumps(report) if args.json else format_guided(report))
    else:
        report = run_suggest_bench(args.trials or 20, seed=args.seed, tasks=args.tasks, log=log)
        print(json.dumps(report) if args.json else format_table(report))
    return 0


def format_guided(report: dict) -> str:
    lines = ["| task | runs | guided | refused again on arrival | activated | completed |", "|---|---|---|---|---|---|"]
    for key, cell in list(report["tasks"].items()) + [("all", report["overall"])]:
        label = TASKS[key].label if key in TASKS else "all"
        lines.append(
            f"| {label} | {cell['runs']} | {cell['guided']} | {cell['second_round']}/{cell['guided']} | {cell['activated']} | {cell['success']} |"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    return arguments.module_main(add_arguments, "python -m sct_drake.experiments.beyond.suggest", __doc__, argv)


if __name__ == "__main__":
    raise SystemExit(main())
