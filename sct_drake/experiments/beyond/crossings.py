"""Randomized crossings: a forearm crosses the mug approach while the task is active,
with and without re-checks.

Run: ``sct-drake crossings [--trials 20] [--seed 0] [--out FILE.jsonl] [--json]``. Each trial is
``diagrams/mug_table_crossing.yaml`` with the forearm's crossing drawn from the seed, simulated
twice (with re-checks and without), driven by the Automaton; ``--out`` appends each run and
resumes. The draw and what is measured: docs/design-notes.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from sct_drake.apps import arguments
from sct_drake.errors import OptionError
from sct_drake.scene.obstacles import ObstaclePose, ObstacleSpec, Waypoint
from sct_drake.scene.scenario import load_scenario, replace, with_state_machine

SCENARIO = "mug_table_crossing"
CROSSING_X = 0.85
Y_END = 0.20
#: Where the forearm's fingertips (0.22 m ahead of its model frame) meet the hand's path, and the
#: approach line's y; its far end is 0.15 m behind its model frame.
PATH_Y, TIP_M = -0.50, 0.22
APPROACH_Y = -0.44
TAIL_M = 0.15
ARRIVE_S = (1.4, 2.4)
HEIGHT_M = (0.78, 0.86)
SPEED_M_S = (0.05, 0.10)


def crossing_draws(trials: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    draws = []
    for k in range(trials):
        arrive, z, speed = float(rng.uniform(*ARRIVE_S)), float(rng.uniform(*HEIGHT_M)), float(rng.uniform(*SPEED_M_S))
        draws.append({"trial": k, "arrive_s": arrive, "z": z, "speed": speed, "y_start": PATH_Y - TIP_M - speed * arrive})
    return draws


def crossing_scenario(base, draw: dict):
    """``base`` with its forearm crossing as ``draw`` says."""
    rpy = [0.0, 0.0, 90.0]
    start = [CROSSING_X, draw["y_start"], draw["z"]]
    end_t = (Y_END - draw["y_start"]) / draw["speed"]
    forearm = ObstacleSpec(
        id="forearm",
        model=base.obstacles[0].model,
        pose=ObstaclePose(xyz=start, rpy_deg=rpy),
        waypoints=[Waypoint(t=end_t, xyz=[CROSSING_X, Y_END, draw["z"]], rpy_deg=rpy)],
    )
    return replace(base, obstacles=[forearm])


def left_at(draw: dict) -> float:
    """When the forearm's far end passed the approach line (s)."""
    return (APPROACH_Y + TAIL_M - draw["y_start"]) / draw["speed"]


def run_crossing(draw: dict, *, recheck: bool, time_limit: float = 40.0) -> dict:
    from sct_drake.apps.simulation import RunOptions, run_simulation

    scenario = with_state_machine(crossing_scenario(load_scenario(SCENARIO), draw), recheck=recheck)
    report = run_simulation(scenario, RunOptions(name=SCENARIO, time_limit=time_limit))
    completed_at = report.details.get("completed_at_s")
    rechecks = report.rechecks or {}
    return draw | {
        "recheck": recheck,
        "collision": bool(report.contacts.get("obstacle_checks")),
        "success": report.success,
        "first_contact_s": (report.contacts.get("first") or {}).get("time_s"),
        "completed_after_s": None if completed_at is None else completed_at - left_at(draw),
        "pauses": rechecks.get("pauses", 0),
        "paused_s": rechecks.get("paused_s", 0.0),
        "wall_time_s": report.wall_time_s,
    }


def summarize(rows: list[dict]) -> dict:
    n = len(rows)
    after = [r for r in rows if r["success"] and r["completed_after_s"] is not None and r["completed_after_s"] >= 0]
    return {
        "trials": n,
        "collisions": sum(r["collision"] for r in rows),
        "successes": sum(r["success"] for r in rows),
        "completed_after_it_left": len(after),
        "completed_after_it_left_fraction": len(after) / n if n else None,
        "paused_trials": sum(r["pauses"] > 0 for r in rows),
        "mean_paused_s": float(np.mean([r["paused_s"] for r in rows])) if rows else None,
    }


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The options of ``sct-drake crossings`` (and of ``python -m sct_drake.experiments.beyond.crossings``)."""
    parser.add_argument("--trials", type=arguments.trial_count, default=20, help="randomized crossings (default: %(default)s)")
    parser.add_argument("--seed", type=arguments.seed, default=0, help="seed of the draws (default: %(default)s)")
    parser.add_argument(
        "--out",
        type=arguments.output_file,
        metavar="FILE.jsonl",
        help="append every run here as a JSON line; the runs already there are not run again (resume)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.set_defaults(run=run)
    return parser


def done_runs(path: Path | None, draws: list[dict]) -> dict:
    """``{(trial, recheck): row}`` of the runs already in ``path`` (resume); :class:`OptionError`
    when a row's draw is not ``draws``' (another seed). A last line cut off mid-write is removed from the file (its run is run again)."""
    if path is None or not path.exists():
        return {}
    done = {}
    lines = path.read_text().splitlines()
    for number, line in enumerate(lines, 1):
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            if number == len(lines):  # cut off while written: dropped from the file, run again
                path.write_text("".join(kept + "\n" for kept in lines[:-1]))
                break
            raise OptionError(f"--out '{path}' line {number}: not a JSON row of this command") from None
        trial = row.get("trial") if isinstance(row, dict) else None
        if not isinstance(trial, int) or trial < 0 or "recheck" not in row:
            raise OptionError(f"--out '{path}' line {number}: not a row of this command (no trial and recheck)")
        if trial < len(draws) and any(row.get(key) != value for key, value in draws[trial].items()):
            raise OptionError(f"--out '{path}' line {number}: trial {trial} is another draw (another seed?); choose another file")
        if trial < len(draws):
            done[(trial, bool(row["recheck"]))] = row
    return done


def run(args) -> int:
    draws = crossing_draws(args.trials, args.seed)
    out = Path(args.out) if args.out else None
    done = done_runs(out, draws)
    if done:
        print(f"crossings: {len(done)} of {2 * len(draws)} runs already in {out}; running the others", file=sys.stderr, flush=True)
    rows = {True: [], False: []}
    for draw in draws:
        for recheck in (True, False):
            row = done.get((draw["trial"], recheck))
            if row is None:
                row = run_crossing(draw, recheck=recheck)
                print(json.dumps(row), file=sys.stderr, flush=True)
                if out:
                    with open(out, "a") as stream:
                        stream.write(json.dumps(row) + "\n")
            rows[recheck].append(row)
    result = {"seed": args.seed, "recheck": summarize(rows[True]), "no_recheck": summarize(rows[False])}
    print(json.dumps(result) if args.json else json.dumps(result, indent=1))
    return 0


def main(argv=None) -> int:
    return arguments.module_main(add_arguments, "python -m sct_drake.experiments.beyond.crossings", __doc__, argv)


if __name__ == "__main__":
    raise SystemExit(main())
