"""``sct-drake sim-driver``: the scenario's plant behind its driver's LCM messages, paced at real
time, standing in for the robot of ``sct-drake run`` in another process (the rehearsal before
the real arm)."""

from __future__ import annotations

import argparse
import json

from sct_drake.apps import arguments
from sct_drake.apps.output import log
from sct_drake.scene.scenario import load_scenario


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("scenario", help="scenario name or file (its driver block; !TorqueLcm {} where it names none)")
    parser.add_argument(
        "--duration", type=arguments.positive_seconds, default=60.0, help="seconds to run at most (default: %(default)s; Ctrl-C ends it)"
    )
    parser.add_argument("--lcm-url", type=arguments.lcm_url, metavar="URL", help="the LCM bus (default: the driver block's lcm_url)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.set_defaults(run=run)
    return parser


def run(args) -> int:
    from pydrake.systems.analysis import Simulator

    from sct_drake.planning.model import PlanningModel
    from sct_drake.station.sim_driver import MakeSimDriverDiagram

    scenario = load_scenario(args.scenario)
    PlanningModel(scenario).check_start()  # a start in collision is refused before anything runs
    built = MakeSimDriverDiagram(scenario, lcm_url=args.lcm_url)
    driver = built.driver
    log(
        f"sim-driver '{args.scenario}': {type(driver).__name__} on {driver.lcm_url}, status on {driver.status_channel} every "
        f"{driver.status_period_s * 1e3:g} ms, commands on {driver.command_channel} (timeout {driver.command_timeout_s * 1e3:g} ms)"
    )
    simulator = Simulator(built.diagram)
    simulator.set_target_realtime_rate(1.0)
    root = simulator.get_mutable_context()
    summary_port, t, holding = built.diagram.GetOutputPort("driver"), 0.0, None
    try:
        while t < args.duration - 1e-9:
            t = min(t + 0.1, args.duration)
            simulator.AdvanceTo(t)
            summary = summary_port.Eval(root)
            if summary["holding"] != holding:
                holding = summary["holding"]
                log(f"  t = {t:5.1f} s  " + ("holding: no fresh command" if holding else "commanded"))
    except KeyboardInterrupt:
        log("sim-driver: interrupted")
    result = {"scenario": args.scenario, "driver": type(driver).__name__, "sim_time_s": float(root.get_time()), **summary_port.Eval(root)}
    if args.json:
        print(json.dumps(result))
    else:
        print(f"sim-driver ran {result['sim_time_s']:.1f} s: {result['timeouts']} command timeout(s), held {result['held_s']:.2f} s")
    return 0
