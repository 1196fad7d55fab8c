"""``sct-drake simulate``: a closed-loop simulation of a scenario's task in which the Automaton (or
a joystick recording) drives the joystick (:func:`sct_drake.apps.simulation.run_simulation`)."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from sct_drake.apps import arguments
from sct_drake.apps.output import log
from sct_drake.errors import OptionError
from sct_drake.scene.drivers import Simulated, TorqueLcm, is_lcm
from sct_drake.scene.joysticks import AutomatonJoystick, BrowserJoystick, ExternalJoystick, RecordedJoystick
from sct_drake.scene.scenario import load_scenario, replace, with_state_machine
from sct_drake.station import live
from sct_drake.station.hosts import host_address


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("scenario", help="scenario name (diagrams/NAME.yaml) or file")
    parser.add_argument("--task", type=arguments.nonempty, help="the task (an object id); default: the scenario's only task")
    parser.add_argument("--time-limit", type=arguments.positive_seconds, default=40.0, help="simulated seconds at most (default: %(default)s)")
    parser.add_argument("--html", type=arguments.output_file, help="write a Meshcat replay here")
    parser.add_argument(
        "--joystick", metavar="FILE.csv", help="replay a joystick recording (header t,axis0,axis1,axis2,mode,abort) instead of the Automaton"
    )
    parser.add_argument(
        "--refinement",
        choices=("deferred", "background", "synchronous"),
        help="how the refined region reaches an activated SCT: deferred (deterministic, a fixed simulated delay; "
        "the scenario's default), background (a worker thread: the wall time it takes, as in teleop), "
        "synchronous (B3-B5 inside the activation)",
    )
    parser.add_argument(
        "--no-recheck",
        action="store_true",
        help="do not re-check the active task as the scene changes (the counterfactual of sct_drake.systems.recheck)",
    )
    parser.add_argument(
        "--through-lcm",
        action="store_true",
        help="the rehearsal of a real arm: the controller drives the scenario's LCM driver (!TorqueLcm where it names none) "
        "and a simulated driver answers, both in this process over memq://",
    )
    parser.add_argument(
        "--realtime", action="store_true", help="pace the simulation at real time (with --through-lcm: the controller's period as a real arm sees it)"
    )
    parser.add_argument(
        "--lcm-log", type=arguments.output_file, metavar="PATH", help="with --through-lcm: write every LCM message to PATH (LCM's log format)"
    )
    parser.add_argument(
        "--host",
        type=host_address,
        metavar="ADDRESS",
        help="also serve the live view on ADDRESS (e.g. 0.0.0.0: every interface), behind a token printed "
        "in its URL; anyone who can reach it can see the scene (default: Meshcat on 127.0.0.1 only)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.set_defaults(run=run)
    return parser


def run(args) -> int:
    from pydrake.geometry import Meshcat, MeshcatParams

    from sct_drake.apps.simulation import RunOptions, run_simulation
    from sct_drake.experiments.table2.loop import host_reference
    from sct_drake.planning import PlanningSubsystem
    from sct_drake.station.diagram import recorded_samples
    from sct_drake.systems.recording import check_recording_plays, load_recording

    scenario = load_scenario(args.scenario)
    source = scenario.joystick
    task = arguments.task_of(scenario, args.task or getattr(source, "task", "") or None)
    if isinstance(source, (BrowserJoystick, ExternalJoystick)) and not args.joystick:
        raise OptionError(f"{scenario.source}: field 'joystick': a !{type(source).__name__} needs a person (sct-drake teleop) or --joystick FILE.csv")
    recording = None
    if args.joystick:
        recording = load_recording(args.joystick)
        source = RecordedJoystick.of(*recording)
    elif isinstance(source, RecordedJoystick):
        recording = recorded_samples(source, scenario)
    if recording is not None:
        check_recording_plays(args.joystick or source.file or scenario.source, recording[0], args.time_limit)
        named = args.joystick or source.file or "(inline)"
        source = RecordedJoystick.of(*recording)  # read once: the diagram gets the samples, not the file again
    scenario = replace(scenario, joystick=dataclasses.replace(source, task=task))  # the flags, applied to the scenario
    if args.lcm_log and not args.through_lcm:
        raise OptionError("--lcm-log needs --through-lcm (without it no message is sent)")
    if args.through_lcm:  # the scenario's driver, on an in-process bus: no traffic leaves this process
        lcm_driver = scenario.driver if is_lcm(scenario.driver) else TorqueLcm()
        scenario = replace(scenario, driver=dataclasses.replace(lcm_driver, lcm_url="memq://"))
    elif is_lcm(scenario.driver):  # simulate drives the simulated plant itself; --through-lcm rehearses the driver
        scenario = replace(scenario, driver=Simulated())
    if args.refinement:
        scenario = with_state_machine(scenario, refinement=args.refinement)
    if args.no_recheck:
        scenario = with_state_machine(scenario, recheck=False)
    planner = PlanningSubsystem(scenario)  # refuses a start in collision before anything is said or built
    meshcat = Meshcat(MeshcatParams(host="127.0.0.1", port=0)) if args.html or args.host else None  # this machine only
    view = live.open_view(meshcat, args.host, log=log) if args.host else None  # --host: a token-gated view there
    log(
        f"simulating '{args.scenario}': "
        + (
            f"the recording {named} drives the joystick"
            if recording is not None
            else "the Automaton drives the joystick"
            if isinstance(source, AutomatonJoystick)
            else f"a simulated user ({source.impairment}) drives the joystick"
        )
    )

    def progress(t, status):
        if abs(t * 10 - round(t * 10)) < 1e-6 and round(t * 10) % 10 == 0:
            log(f"  t = {t:4.1f} s  mode {status['mode']:<7} state {status['sct_state'] or '-'}")

    watch = RunOptions(name=args.scenario, time_limit=args.time_limit, lcm_log=str(args.lcm_log) if args.lcm_log else None, realtime=args.realtime)
    report = run_simulation(scenario, watch, meshcat=meshcat, planner=planner, progress=progress)
    if view is not None:
        view.close()
    if args.html:
        Path(args.html).write_text(meshcat.StaticHtml())  # checked writable by arguments.output_file before the run
        log(f"replay written to {args.html}")
    result = report.to_json()
    # This host's pace beside ours: the same plant alone (no Python systems), held at its start.
    reference = host_reference(scenario)
    if args.json:
        print(json.dumps({**result, "host_reference_cpu_realtime_factor": round(reference, 2)}))
        return 0
    for line in report.summary_lines(args.scenario):
        print(line)
    print(
        f"simulated {report.sim_time_s:.1f} s in {report.wall_time_s:.2f} s: realtime factor {report.realtime_factor:.1f} "
        f"({report.cpu_realtime_factor:.1f} by CPU time); this host runs the plant alone at {reference:.1f}"
    )
    return 0
