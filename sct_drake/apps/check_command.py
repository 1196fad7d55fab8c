"""``sct-drake check``: feasibility (A1-A2) and refinement (B3-B4) of a task from a scenario's
start, and with ``--suggest`` the fallback search for an activation pose on a refusal."""

from __future__ import annotations

import argparse
import json
import math

from sct_drake.apps import arguments
from sct_drake.apps.output import log
from sct_drake.planning.fallback import DEFAULT_BUDGET_S as DEFAULT_SUGGEST_BUDGET_S
from sct_drake.planning.refinement import RefinementSettings
from sct_drake.scene.scenario import load_scenario


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("scenario", help="scenario name (diagrams/NAME.yaml) or file")
    parser.add_argument("--task", type=arguments.nonempty, help="the task (an object id); default: the scenario's only task")
    parser.add_argument(
        "--samples",
        type=arguments.positive_int,
        default=RefinementSettings.max_samples,
        help="roadmap samples of the refinement (default: %(default)s)",
    )
    parser.add_argument("--seed", type=arguments.seed, default=0, help="seed of the refinement (default: %(default)s)")
    parser.add_argument(
        "--suggest",
        action="store_true",
        help="on a refusal, search nearby activation poses from which the task is feasible (JSON: suggestion, suggestion_reason)",
    )
    parser.add_argument(
        "--radius",
        type=arguments.length_up_to(2.0, "distance"),
        default=0.3,
        help="--suggest: search radius in m, position and 0.1 m per rad of rotation (default: %(default)s)",
    )
    parser.add_argument(
        "--budget",
        type=arguments.positive_seconds,
        default=DEFAULT_SUGGEST_BUDGET_S,
        help="--suggest: wall-clock cap of the search in s (default: %(default)s)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.set_defaults(run=run)
    return parser


def _shown(row: int, lo: float, hi: float) -> str:
    """``[lo, hi]`` with its unit: m for x y z, rad (and degrees) for the angles."""
    if row < 3:
        return f"[{lo:7.3f}, {hi:7.3f}] m"
    return f"[{lo:7.3f}, {hi:7.3f}] rad ({math.degrees(lo):.0f} to {math.degrees(hi):.0f} deg)"


def format_bounds(template, refined=None) -> list[str]:
    """The free rows of a TSR's bounds with their units, the refined ones beside; the fixed rows
    named in one line."""
    from sct_drake.geometry.tsr import ROW_NAMES

    lines, fixed = [], []
    for row, name in enumerate(ROW_NAMES):
        lo, hi = template[row]
        if lo == hi:
            fixed.append(f"{name} {lo:g}")
            continue
        line = f"  {name:<5} {_shown(row, lo, hi)}"
        if refined is not None:
            line += f"  ->  {_shown(row, *refined[row])}"
        lines.append(line)
    if fixed:
        lines.append("  fixed: " + ", ".join(fixed) + " (m, rad)")
    return lines


def run(args) -> int:
    from sct_drake.planning import PlanningSubsystem, RefinementSettings

    scenario = load_scenario(args.scenario)
    task = arguments.task_of(scenario, args.task)
    planner = PlanningSubsystem(scenario, settings=RefinementSettings(max_samples=args.samples, seed=args.seed))
    log(f"checking task '{task}' of '{args.scenario}' from its start configuration")
    result = planner.plan_from_start(task)
    report = result.to_json()
    report["scenario"] = args.scenario
    fallback = None
    if args.suggest:
        fallback = _suggestion(planner, task, result, args)
        report["suggestion"] = fallback.suggestion.to_json() if fallback and fallback.suggestion else None
        report["suggestion_reason"] = "feasible from here: no suggestion needed" if fallback is None else fallback.reason
    if args.json:
        print(json.dumps(report))
        return 0
    timing = report["timing_s"]
    if result.feasible:
        grown = len(result.refinement.samples) - 1  # the roadmap's root is the entry of A1-A2's path
        print(
            f"task '{task}': feasible (A1-A2 {timing['feasibility'] * 1000:.1f} ms); refined in "
            f"{timing['refinement'] * 1000:.1f} ms from the entry and {grown} roadmap sample(s) (--samples {args.samples}), "
            f"SCT instantiated in {timing['instantiation'] * 1000:.2f} ms"
        )
        print("the task region's free bounds, template -> refined:")
        print("\n".join(format_bounds(result.bounds, result.refinement.bounds)))
    else:
        reason = result.reason
        print(
            f"task '{task}': infeasible at step {report['failed_step']} (towards via point '{report['failed_via']}'), "
            f"{timing['feasibility'] * 1000:.1f} ms"
        )
        print(f"reason: {reason.kind}: {reason.detail}")
        if reason.bodies:
            print("bodies: " + ", ".join(reason.bodies))
        print("shared control stays off")
        if fallback is not None:
            from sct_drake.planning.fallback import describe_result

            print("\n".join(describe_result(fallback)))
    return 0


def _suggestion(planner, task: str, result, args):
    """The fallback search for a nearby activation pose on a refusal (None when the task is feasible)."""
    from sct_drake.planning.fallback import suggest_activation_pose

    if result.feasible:
        return None
    log(f"searching activation poses within {args.radius:.2f} m from which '{task}' is feasible")
    return suggest_activation_pose(
        planner.connector,
        planner.tasks()[task],
        planner.model.plant.GetDefaultPositions(),
        radius_m=args.radius,
        seed=args.seed,
        budget_s=args.budget,
    )
