"""The ``sct-drake`` command line.

Every subcommand has ``--help``. Exit status 0 on a completed run, 2 on bad input with a one-line
error naming the problem (never a traceback for a user mistake: argparse's usage errors and any
:class:`~sct_drake.errors.SctDrakeError` a subcommand raises; an output that cannot be written,
stdout full or closed or a full disk, is one line and status 2 too; any other exception is a bug
and keeps its traceback). Logs go to stderr; ``--json`` prints one JSON object on stdout.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from sct_drake.station import live

from sct_drake.apps import options
from sct_drake.errors import SctDrakeError
from sct_drake.experiments import crossings, reachability, study
from sct_drake.planning.fallback import DEFAULT_BUDGET_S as DEFAULT_SUGGEST_BUDGET_S
from sct_drake.planning.refinement import RefinementSettings
from sct_drake.scene.scenario import DEFAULT_SCENARIO, ScenarioError, load_scenario, scenario_path

EXIT_BAD_INPUT = 2


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors: one line, status 2
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def _log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def model_summary(handles) -> dict:
    """DOFs, joint limits and objects of a built scene."""
    plant = handles.plant
    lower, upper = handles.arm_position_limits()
    arm = []
    for joint, lo, hi, vel, effort in zip(handles.arm_joints, lower, upper, handles.arm_velocity_limits(), handles.arm_effort_limits()):
        # A continuous joint's limits are null (JSON has no infinity).
        arm.append({"joint": joint.name(), "lower_rad": float(lo) if np.isfinite(lo) else None, "upper_rad": float(hi) if np.isfinite(hi) else None,
                    "velocity_rad_s": float(vel), "effort_nm": float(effort)})
    return {
        "robot_dofs": len(handles.arm_joints),
        "hand_dofs": len(handles.hand_joints),
        "passive_joints": [joint.name() for joint in handles.passive_joints],  # no actuator, no command
        "plant_positions": plant.num_positions(),
        "arm_joints": arm,
        "objects": [{"id": o.id, "class": o.object_class, "xyz": list(o.pose.xyz), "fixed": o.fixed} for o in handles.scenario.objects],
        "virtual_walls": handles.virtual_walls is not None,
    }


def _write_html(meshcat, path: Path) -> None:
    path.write_text(meshcat.StaticHtml())  # checked writable by options.output_file before the run


def task_of(scenario, task: str | None) -> str:
    """The task to run: ``task``, or the scenario's only one; :class:`ScenarioError` naming the
    scenario's tasks when it is not one of them (checked before anything is built)."""
    from sct_drake.scene.tasks import template_for_class

    known = [item.id for item in scenario.objects if template_for_class(item.object_class) is not None]
    if task is None:
        if len(known) != 1:
            raise ScenarioError(f"{scenario.source}: {len(known)} tasks ({', '.join(known) or 'none'}); choose one with --task")
        return known[0]
    if task not in known:
        raise ScenarioError(f"{scenario.source}: unknown task '{task}' (tasks: {', '.join(known) or 'none'})")
    return task


def cmd_demo(args) -> int:
    from sct_drake.apps.demo import format_summary, run_demo

    html = Path(args.html)  # the mug replay; the refusal's goes next to it
    options.check_output_file(html.with_name(html.stem + "_sideboard" + html.suffix), "--html (the second replay)")
    summary = run_demo(html, log=_log)
    if args.json:
        print(json.dumps(summary))
    else:
        print(format_summary(summary))
    return 0


def cmd_model(args) -> int:
    """The model summary of a scenario (DOFs, joint limits, objects) and a short posture hold."""
    from pydrake.systems.analysis import Simulator

    from sct_drake.station.diagram import make_posture_hold_diagram
    from sct_drake.planning.ik import resolve_start_pose
    from sct_drake.planning.model import PlanningModel

    scenario = resolve_start_pose(load_scenario(args.scenario))  # a start_pose: the configuration it is solved into
    PlanningModel(scenario).check_start()  # a start in collision is refused, not held
    built = make_posture_hold_diagram(scenario)
    handles = built.handles
    simulator = Simulator(built.diagram)
    plant_context = handles.plant.GetMyContextFromRoot(simulator.get_context())
    X_start = handles.end_effector_frame.CalcPoseInWorld(plant_context)
    wall = time.perf_counter()
    simulator.AdvanceTo(args.duration)
    wall = time.perf_counter() - wall
    drift = float(np.linalg.norm(handles.end_effector_frame.CalcPoseInWorld(plant_context).translation() - X_start.translation()))
    summary = model_summary(handles)
    summary.update({"scenario": args.scenario, "sim_time_s": args.duration, "wall_time_s": wall, "end_effector_drift_m": drift})
    if args.json:
        print(json.dumps(summary))
        return 0
    print(f"scenario {args.scenario}: {summary['robot_dofs']}-DOF arm, {summary['hand_dofs']} finger joints, {summary['plant_positions']} plant positions")
    print("arm joint limits (deg):")
    for joint in summary["arm_joints"]:
        limits = "   continuous   " if joint["lower_rad"] is None or joint["upper_rad"] is None else \
            f"[{np.degrees(joint['lower_rad']):7.1f}, {np.degrees(joint['upper_rad']):6.1f}]"
        print(f"  {joint['joint']:<16} {limits}  {joint['velocity_rad_s']:.1f} rad/s  {joint['effort_nm']:.0f} Nm")
    if summary["passive_joints"]:
        print("passive joints (in neither robot.arm_joints nor robot.hand_joints: no torque): " + ", ".join(summary["passive_joints"]))
    print("objects: " + ", ".join(f"{o['id']} ({o['class']})" for o in summary["objects"]))
    print(f"virtual walls: {'on' if summary['virtual_walls'] else 'off'}")
    print(f"held the start posture for {args.duration:.1f} s: end-effector drift {drift * 1000:.2f} mm")
    return 0


def _format_bounds(bounds) -> list[str]:
    from sct_drake.geometry.tsr import ROW_NAMES

    return [f"  {name:<5} [{lo:8.3f}, {hi:8.3f}]" for name, (lo, hi) in zip(ROW_NAMES, bounds)]


def cmd_check(args) -> int:
    from sct_drake.planning import PlanningSubsystem, RefinementSettings

    scenario = load_scenario(args.scenario)
    task = task_of(scenario, args.task)
    planner = PlanningSubsystem(scenario, settings=RefinementSettings(max_samples=args.samples, seed=args.seed))
    _log(f"checking task '{task}' of '{args.scenario}' from its start configuration")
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
        print(f"task '{task}': feasible (A1-A2 {timing['feasibility'] * 1000:.1f} ms); refined in "
              f"{timing['refinement'] * 1000:.1f} ms from {len(result.refinement.samples)} roadmap samples, "
              f"SCT instantiated in {timing['instantiation'] * 1000:.2f} ms")
        print("template bounds:")
        print("\n".join(_format_bounds(result.bounds)))
        print("refined bounds:")
        print("\n".join(_format_bounds(result.refinement.bounds)))
    else:
        reason = result.reason
        print(f"task '{task}': infeasible at step {report['failed_step']} (towards via point '{report['failed_via']}'), "
              f"{timing['feasibility'] * 1000:.1f} ms")
        print(f"reason: {reason.kind}: {reason.detail}")
        if reason.bodies:
            print("bodies: " + ", ".join(reason.bodies))
        print("shared control stays off")
        if fallback is not None:
            from sct_drake.planning.fallback import describe_result

            print("\n".join(describe_result(fallback)))
    return 0


def _suggestion(planner, task: str, result, args):
    """The fallback search of issue 16 on a refusal (None when the task is feasible)."""
    from sct_drake.planning.fallback import suggest_activation_pose

    if result.feasible:
        return None
    _log(f"searching activation poses within {args.radius:.2f} m from which '{task}' is feasible")
    return suggest_activation_pose(planner.connector, planner.tasks()[task], planner.model.plant.GetDefaultPositions(),
                                   radius_m=args.radius, seed=args.seed, budget_s=args.budget)


# The tasks of ``sct-drake bench`` (sct_drake.experiments.bench.TASKS; kept here so that building
# the parser does not import the planner).
BENCH_TASKS = ("mug", "container", "drawer_h")
BENCH_DEFAULT_TRIALS = 20


def cmd_bench(args) -> int:
    from sct_drake.experiments.bench import TASKS, format_table, run_bench

    for task in args.tasks:  # another robot's scenarios: an unknown one is refused before anything is printed
        scenario_path(TASKS[task].scenario + args.scenario_suffix)
    if args.suggest:  # issue 16: the fallback search on the bench's infeasible starts (sct_drake.experiments.suggest)
        from sct_drake.experiments.suggest import format_table as suggest_table, run_suggest_bench

        report = run_suggest_bench(args.trials, seed=args.seed, tasks=args.tasks, log=_log)
        print(json.dumps(report) if args.json else suggest_table(report))
        return 0
    _log(f"bench: {args.trials} infeasible + {args.trials} feasible trials per task, tasks {', '.join(args.tasks)}, seed {args.seed}")
    report = run_bench(args.trials, seed=args.seed, tasks=args.tasks, samples=args.samples, baseline=not args.no_baseline, log=_log,
                       scenario_suffix=args.scenario_suffix)
    print(json.dumps(report) if args.json else format_table(report))
    return 0


def cmd_simulate(args) -> int:
    from pydrake.geometry import Meshcat, MeshcatParams

    from sct_drake.planning import PlanningSubsystem
    from sct_drake.apps.simulation import run_simulation
    from sct_drake.systems.recording import check_recording_plays, load_recording

    scenario = load_scenario(args.scenario)
    task = task_of(scenario, args.task)
    recording = load_recording(args.joystick) if args.joystick else None
    if recording is not None:
        check_recording_plays(args.joystick, recording[0], args.time_limit)
    planner = PlanningSubsystem(scenario)  # refuses a start in collision before anything is said or built
    meshcat = Meshcat(MeshcatParams(host="127.0.0.1", port=0)) if args.html or args.host else None  # this machine only
    view = live.open_view(meshcat, args.host, log=_log) if args.host else None  # --host: a token-gated view there
    _log(f"simulating '{args.scenario}': " + (f"the recording {args.joystick} drives the joystick" if recording else "the Automaton drives the joystick"))

    def progress(t, status):
        if abs(t * 10 - round(t * 10)) < 1e-6 and round(t * 10) % 10 == 0:
            _log(f"  t = {t:4.1f} s  mode {status['mode']:<7} state {status['sct_state'] or '-'}")

    report = run_simulation(scenario, name=args.scenario, task=task, meshcat=meshcat, time_limit=args.time_limit, progress=progress,
                            joystick=recording, planner=planner, refinement=args.refinement, recheck=False if args.no_recheck else None)
    if view is not None:
        view.close()
    if args.html:
        _write_html(meshcat, Path(args.html))
        _log(f"replay written to {args.html}")
    result = report.to_json()
    if args.json:
        print(json.dumps(result))
        return 0
    for line in report.summary_lines(args.scenario):
        print(line)
    print(f"simulated {report.sim_time_s:.1f} s in {report.wall_time_s:.2f} s: realtime factor {report.realtime_factor:.1f} "
          f"({report.cpu_realtime_factor:.1f} by CPU time)")
    return 0


# The experiments of ``sct-drake sweep`` (sct_drake.experiments.sweep.EXPERIMENTS / DEFAULT_TRIALS;
# kept here so that building the parser does not import the planner).
SWEEP_EXPERIMENTS = ("drawer-v", "mug")
SWEEP_DEFAULT_TRIALS = {"drawer-v": 400, "mug": 20}


def cmd_sweep(args) -> int:
    from sct_drake.experiments.metrics import format_metrics
    from sct_drake.experiments.sweep import default_out, run_sweep

    trials = args.trials if args.trials is not None else SWEEP_DEFAULT_TRIALS[args.experiment]
    out = Path(args.out) if args.out else default_out(args.experiment, args.scenario)
    if args.scheduler and args.workers != 1:
        _log(f"sweep: --workers {args.workers} is ignored with --scheduler (the cluster has its own workers)")
    try:
        report = run_sweep(args.experiment, trials, workers=args.workers, scheduler=args.scheduler, out=out, seed=args.seed, log=_log,
                           scenario=args.scenario)
    except KeyboardInterrupt:
        return 130
    for error in report["errors"]:
        _log(f"sweep: trial {error['trial_id']} failed to run: {error['error']}")
    if args.json:
        print(json.dumps(report))
    else:
        print(format_metrics(args.experiment, report))
        print(f"rows: {report['csv']}; metrics: {report['metrics']}" + "".join(f"; plot: {p}" for p in report["plots"]))
    if report["errors"]:
        _log(f"sweep: {len(report['errors'])} trials raised and are not recorded; rerun the same command to retry them")
        return 1
    return 0


def diagram_svg(scenario_name: str) -> tuple[str, str]:
    """(normalized Graphviz source, its sha256) of the shared-control diagram of a scenario."""
    import hashlib

    from sct_drake.station.diagram import MakeSharedControlDiagram

    built = MakeSharedControlDiagram(load_scenario(scenario_name), source="none")
    import re

    text = built.diagram.GetGraphvizString(max_depth=1)
    # Drake names nodes by process-wide system ids; number them in order of appearance instead.
    ids: dict[str, str] = {}
    text = re.sub(r"(?<=[s_r])\d+", lambda m: ids.setdefault(m.group(0), str(len(ids))), text)
    lines = text.splitlines()
    # Drake lists edges in an unspecified order; sort the edge lines so the source is stable.
    edges = sorted(line for line in lines if "->" in line)
    body = [line for line in lines if "->" not in line]
    source = "\n".join(body[:-1] + edges + body[-1:]) + "\n"
    return source, hashlib.sha256(source.encode()).hexdigest()


def cmd_diagram(args) -> int:
    import shutil
    import subprocess

    from sct_drake.scene.scenario import DIAGRAMS_DIR, REPOSITORY_ROOT, scenario_path

    name = scenario_path(args.scenario).stem
    load_scenario(args.scenario)  # a bad scenario is refused before the output path and the diagram
    # In a checkout the SVG goes next to the scenarios; from an installed package, here.
    default_dir = DIAGRAMS_DIR if DIAGRAMS_DIR == REPOSITORY_ROOT / "diagrams" else Path.cwd()
    out = args.out if args.out else options.check_output_file(default_dir / f"{name}.svg", "the diagram (choose a path with --out)")
    source, digest = diagram_svg(args.scenario)
    dot = shutil.which("dot")
    if dot is None:
        dot_file = out.with_suffix(".dot")
        dot_file.write_text(source)
        print(f"wrote {dot_file} (Graphviz 'dot' is not installed: apt-get install graphviz, then: dot -Tsvg {dot_file} -o {out})")
        return 0
    svg = subprocess.run([dot, "-Tsvg"], input=source, capture_output=True, text=True, check=True).stdout
    out.write_text(svg.replace("<svg ", f"<!-- sct-drake diagram source sha256: {digest} -->\n<svg ", 1))
    print(f"wrote {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _ArgumentParser(prog="sct-drake", description="Shared Control Templates with feasibility checks, on Drake.")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_ArgumentParser)
    demo = commands.add_parser("demo", help="the main job: the mug story and the refusal of Fig. 5, with Meshcat replays")
    demo.add_argument("--html", type=options.output_file, default="sct_drake_demo.html", help="where to write the Meshcat replay (default: %(default)s)")
    demo.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    demo.set_defaults(run=cmd_demo)
    model = commands.add_parser("model", help="model summary of a scenario (DOFs, joint limits, objects) and a posture hold")
    model.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO, help="scenario name or file (default: %(default)s)")
    model.add_argument("--duration", type=options.positive_seconds, default=2.0, help="simulated seconds (default: %(default)s)")
    model.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    model.set_defaults(run=cmd_model)
    check = commands.add_parser("check", help="feasibility (A1-A2) and refinement (B3-B4) from a scenario's start")
    check.add_argument("scenario", help="scenario name (diagrams/NAME.yaml) or file")
    check.add_argument("--task", type=options.nonempty, help="the task (an object id); default: the scenario's only task")
    check.add_argument("--samples", type=options.positive_int, default=RefinementSettings.max_samples, help="roadmap samples of the refinement (default: %(default)s)")
    check.add_argument("--seed", type=options.seed, default=0, help="seed of the refinement (default: %(default)s)")
    check.add_argument("--suggest", action="store_true",
                       help="on a refusal, search nearby activation poses from which the task is feasible (JSON: suggestion, suggestion_reason)")
    check.add_argument("--radius", type=options.length_up_to(2.0, "distance"), default=0.3,
                       help="--suggest: search radius in m, position and 0.1 m per rad of rotation (default: %(default)s)")
    check.add_argument("--budget", type=options.positive_seconds, default=DEFAULT_SUGGEST_BUDGET_S,
                       help="--suggest: wall-clock cap of the search in s (default: %(default)s)")
    check.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    check.set_defaults(run=cmd_check)
    simulate = commands.add_parser("simulate", help="closed-loop simulation in which the Automaton drives the joystick")
    simulate.add_argument("scenario", help="scenario name (diagrams/NAME.yaml) or file")
    simulate.add_argument("--task", type=options.nonempty, help="the task (an object id); default: the scenario's only task")
    simulate.add_argument("--time-limit", type=options.positive_seconds, default=40.0, help="simulated seconds at most (default: %(default)s)")
    simulate.add_argument("--html", type=options.output_file, help="write a Meshcat replay here")
    simulate.add_argument("--joystick", metavar="FILE.csv", help="replay a joystick recording (header t,axis0,axis1,axis2,mode,abort) instead of the Automaton")
    simulate.add_argument("--refinement", choices=("deferred", "background", "synchronous"),
                          help="how the refined region reaches an activated SCT: deferred (deterministic, a fixed simulated delay; "
                               "the scenario's default), background (a worker thread: the wall time it takes, as in teleop), "
                               "synchronous (B3-B5 inside the activation)")
    simulate.add_argument("--no-recheck", action="store_true",
                          help="do not re-check the active task as the scene changes (the counterfactual of sct_drake.systems.recheck)")
    simulate.add_argument("--host", type=live.host_address, metavar="ADDRESS",
                          help="also serve the live view on ADDRESS (e.g. 0.0.0.0: every interface), behind a token printed "
                               "in its URL; anyone who can reach it can see the scene (default: Meshcat on 127.0.0.1 only)")
    simulate.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    simulate.set_defaults(run=cmd_simulate)
    from sct_drake.apps import teleop

    teleop.add_arguments(commands.add_parser("teleop", help="interactive shared control in the browser (keyboard and gamepad)"))
    diagram = commands.add_parser("diagram", help="write the shared-control diagram's Graphviz as diagrams/<scenario>.svg")
    diagram.add_argument("scenario", help="scenario name (diagrams/NAME.yaml) or file")
    diagram.add_argument("--out", type=options.output_file, help="where to write the SVG (default: diagrams/<scenario>.svg)")
    diagram.set_defaults(run=cmd_diagram)
    bench = commands.add_parser("bench", help="computation times of A1-B5 (Table II) and the Drake baseline")
    bench.add_argument("--trials", type=options.trial_count, default=BENCH_DEFAULT_TRIALS,
                       help="infeasible and feasible trials per task (default: %(default)s)")
    bench.add_argument("--tasks", nargs="+", choices=BENCH_TASKS, default=list(BENCH_TASKS), metavar="TASK",
                       help=f"tasks to run ({', '.join(BENCH_TASKS)}; default: all)")
    bench.add_argument("--seed", type=options.seed, default=0, help="seed of the draws and the refinement (default: %(default)s)")
    bench.add_argument("--samples", type=options.positive_int, default=RefinementSettings.max_samples, help="roadmap samples of the refinement (default: %(default)s)")
    bench.add_argument("--no-baseline", action="store_true", help="skip the Drake DiffIK + collision checker baseline")
    bench.add_argument("--scenario-suffix", default="", metavar="SUFFIX",
                       help="run the tasks on their scenarios with this suffix, e.g. _jaco2 for the JACO2 (mug_table_jaco2, ...)")
    bench.add_argument("--suggest", action="store_true", help="instead: the fallback search (check --suggest) on the infeasible "
                       "starts, each suggestion simulated closed-loop (share suggested, share succeeded, search times)")
    bench.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    bench.set_defaults(run=cmd_bench)
    sweep = commands.add_parser("sweep", help="activation sweeps: prediction vs ground truth (Table I, Fig. 8, Fig. 9)")
    sweep.add_argument("experiment", choices=SWEEP_EXPERIMENTS, help="drawer-v (sec. VI-A, Fig. 8) or mug (sec. VI-B, Fig. 9)")
    sweep.add_argument("--trials", type=options.trial_count,
                       help="trials (default: " + ", ".join(f"{k} {v}" for k, v in SWEEP_DEFAULT_TRIALS.items()) + ")")
    sweep.add_argument("--workers", type=options.positive_int, default=1, help="local worker processes (default: %(default)s)")
    sweep.add_argument("--scheduler", type=options.nonempty, metavar="ADDRESS", help="run on this Dask distributed scheduler instead (needs sct-drake[dask])")
    sweep.add_argument("--out", help="output directory, resumed if it holds a trials.csv (default: results/<experiment>/)")
    sweep.add_argument("--seed", type=options.seed, default=0, help="seed of the trial draws (default: %(default)s)")
    sweep.add_argument("--scenario", type=options.nonempty,
                       help="run the experiment on another scenario of its task, e.g. another robot's (drawer_v_jaco2); "
                            "default: drawer_v / mug_table; output default results/<experiment>-<scenario>/")
    sweep.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    sweep.set_defaults(run=cmd_sweep)
    crossings.add_arguments(commands.add_parser("crossings", help="randomized forearm crossings of the mug approach, with and without re-checks (issue 15)"))
    study.add_arguments(commands.add_parser("study", help="simulated users with impaired input: no shared control, SCTs by distance, the framework (issue 19)"))
    reachability.add_arguments(commands.add_parser("reachability", help="build (once, cached) and describe the robot's reachability map (issue 17)"))
    return parser


def error_line(error: SctDrakeError) -> str:
    """``sct-drake: error: <message>`` on one line (a message's line breaks become spaces)."""
    message = " ".join(line.strip() for line in str(error).splitlines() if line.strip())
    return f"sct-drake: error: {message or type(error).__name__}"


def main(argv: list[str] | None = None) -> int:
    """Run one subcommand; a user's mistake (any :class:`~sct_drake.errors.SctDrakeError`) is one line on
    stderr and exit status 2, and so is an output that cannot be written (stdout full or closed, a
    full disk: :mod:`sct_drake.apps.output`); any other exception is a bug and keeps its traceback."""
    from sct_drake.apps.output import guarded_stdout, output_error

    try:
        with guarded_stdout():
            args = build_parser().parse_args(argv)
            return args.run(args)
    except SctDrakeError as error:
        print(error_line(error), file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as error:
        problem = output_error(error)
        if problem is None:
            raise
        print(error_line(problem), file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
