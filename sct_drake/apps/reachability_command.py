"""``sct-drake reachability SCENARIO``: the reachability map of the scenario's robot, built once and
cached (the map itself: :mod:`sct_drake.planning.reachability_map`).

Run: ``sct-drake reachability SCENARIO [--samples N] [--voxel M] [--directions K] [--seed S]
[--rebuild] [--json]``. Reported: the file, its size, the build time, the voxels reached, the shell
and what a query costs. Details: docs/design-notes.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from sct_drake.apps import arguments
from sct_drake.planning.model import PlanningModel
from sct_drake.planning.reachability_map import ReachabilitySettings, load_or_build
from sct_drake.scene.scenario import load_scenario

#: Random poses the query costs are measured on.
QUERY_POSES = 2000
_DEFAULTS = ReachabilitySettings()


def _directions(text: str) -> int:
    value = arguments.positive_int(text)
    if value > 64:
        raise argparse.ArgumentTypeError(f"must be at most 64, got {text}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The options of ``sct-drake reachability`` (and of ``python -m sct_drake.apps.reachability_command``)."""
    parser.add_argument("scenario", help="scenario name (diagrams/NAME.yaml) or file: the map is its robot's")
    parser.add_argument(
        "--samples",
        type=arguments.positive_int,
        default=_DEFAULTS.samples,
        help="configurations sampled for the capability map (default: %(default)s)",
    )
    parser.add_argument("--voxel", type=arguments.length_up_to(1.0), default=_DEFAULTS.voxel_m, help="voxel edge in m (default: %(default)s)")
    parser.add_argument(
        "--directions",
        type=_directions,
        default=_DEFAULTS.direction_bins,
        help="approach-direction bins per voxel, at most 64 (default: %(default)s)",
    )
    parser.add_argument("--seed", type=arguments.seed, default=_DEFAULTS.seed, help="seed of the samples (default: %(default)s)")
    parser.add_argument("--rebuild", action="store_true", help="build the map again even if the cache holds it")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.set_defaults(run=run)
    return parser


def progress_bar(stream=None, width: int = 40):
    """``progress(done, total)`` drawing a bar on ``stream`` (default: stderr; one line, redrawn)."""
    started = time.perf_counter()
    stream = stream or sys.stderr

    def progress(done: int, total: int) -> None:
        filled = int(width * done / total)
        stream.write(
            f"\rbuilding the reachability map [{'#' * filled}{'.' * (width - filled)}] {100 * done / total:3.0f}% "
            f"{done}/{total} samples, {time.perf_counter() - started:.1f} s"
        )
        if done >= total:
            stream.write("\n")
        stream.flush()

    return progress


def query_costs(reach_map, model: PlanningModel, count: int = QUERY_POSES, seed: int = 0) -> dict:
    """Median microseconds per query over ``count`` random poses within a metre of the arm's base."""
    rng = np.random.default_rng(seed)
    base = model.handles.arm_joints[0].frame_on_parent().CalcPoseInWorld(model.plant.CreateDefaultContext()).translation()
    poses = [RigidTransform(RollPitchYaw(rng.uniform(-np.pi, np.pi, 3)), base + rng.uniform(-1.0, 1.0, 3)) for _ in range(count)]
    tolerance = model.scenario.control.tolerances.transition_position_m
    costs = {}
    for name, query in (
        ("beyond_reach", lambda X: reach_map.beyond_reach(X.translation(), tolerance)),
        ("reached", reach_map.reached),
        ("seed", reach_map.seed),
    ):
        times = []
        for X in poses:
            started = time.perf_counter()
            query(X)
            times.append(time.perf_counter() - started)
        costs[name] = float(np.median(times) * 1e6)
    return costs


def run(args) -> int:
    scenario = load_scenario(args.scenario)
    model = PlanningModel(scenario)
    settings = ReachabilitySettings(samples=args.samples, voxel_m=args.voxel, direction_bins=args.directions, seed=args.seed)
    started = time.perf_counter()
    reach_map, path, cached, size = load_or_build(model.handles, settings, rebuild=args.rebuild, progress=progress_bar())
    shell = reach_map.shell
    report = {
        "scenario": args.scenario,
        "robot": str(scenario.robot.model),
        "file": str(path),
        "cached": cached,
        "size_bytes": size,
        "build_time_s": reach_map.meta.get("build_time_s"),
        "load_time_s": time.perf_counter() - started if cached else None,
        "samples": settings.samples,
        "voxel_m": settings.voxel_m,
        "direction_bins": settings.direction_bins,
        "voxels": int(np.prod(reach_map.shape)),
        "reached_voxels": int(reach_map.meta.get("reached_voxels", 0)),
        "seeds": int(len(reach_map.seed_keys)),
        "shell": {"enabled": shell.enabled, "centres": int(len(shell.centres)), "slack_m": shell.slack, "reach_m": shell.reach},
        "query_us": query_costs(reach_map, model),
    }
    if args.json:
        print(json.dumps(report))
        return 0
    print(f"reachability map of {report['robot']} ({'loaded from the cache' if cached else 'built'}): {path}")
    print(
        f"  {size / 1e6:.1f} MB; built in {report['build_time_s']:.1f} s from {settings.samples} samples; "
        f"{report['reached_voxels']} of {report['voxels']} voxels of {settings.voxel_m * 100:.0f} cm reached, {settings.direction_bins} directions each"
    )
    print(
        f"  shell: {report['shell']['centres']} shoulder places, slack {shell.slack * 1000:.2f} mm, reach {shell.reach:.3f} m"
        + ("" if shell.enabled else " (off: an arm joint is not revolute)")
    )
    print("  query by pose: " + ", ".join(f"{name} {us:.1f} us" for name, us in report["query_us"].items()))
    return 0


def main(argv=None) -> int:
    return arguments.module_main(add_arguments, "python -m sct_drake.apps.reachability_command", __doc__, argv)


if __name__ == "__main__":
    raise SystemExit(main())
