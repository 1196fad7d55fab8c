"""``sct-drake run``: the shared-control diagram against an arm's LCM driver (the scenario's
``driver`` block), paced at real time: the real arm, or ``sct-drake sim-driver`` in another
process on the same bus."""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

from sct_drake.apps import arguments
from sct_drake.apps.output import log
from sct_drake.errors import OptionError
from sct_drake.scene.drivers import is_lcm
from sct_drake.scene.scenario import load_scenario, replace

#: Wall seconds to wait for the driver's first status before giving up.
WAIT_FOR_STATUS_S = 5.0


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("scenario", help="scenario name or file, with a driver block (e.g. driver: !TorqueLcm {lcm_url: ...})")
    parser.add_argument(
        "--duration", type=arguments.positive_seconds, default=60.0, help="seconds to run at most (default: %(default)s; Ctrl-C ends it)"
    )
    parser.add_argument("--lcm-url", type=arguments.lcm_url, metavar="URL", help="the LCM bus (default: the driver block's lcm_url)")
    parser.add_argument(
        "--wait",
        type=arguments.positive_seconds,
        default=WAIT_FOR_STATUS_S,
        help="seconds to wait for the driver's first status (default: %(default)s)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.set_defaults(run=run)
    return parser


def wait_for_status(bus, channel: str, seconds: float, lcm_type=None):
    """The first status (an ``lcm_type``, default ``lcmt_panda_status``) on ``channel`` within
    ``seconds`` (wall), or None."""
    import drake

    lcm_type = lcm_type or drake.lcmt_panda_status
    received = []
    bus.Subscribe(channel, lambda data: received.append(lcm_type.decode(data)))
    deadline = time.monotonic() + seconds
    while not received and time.monotonic() < deadline:
        bus.HandleSubscriptions(50)
    return received[0] if received else None


def run(args) -> int:
    from pydrake.systems.analysis import Simulator

    from sct_drake.planning import PlanningSubsystem
    from sct_drake.station.diagram import MakeSharedControlDiagram
    from sct_drake.station.log_replay import message_types, status_positions

    scenario = load_scenario(args.scenario)
    if not is_lcm(scenario.driver):
        raise OptionError(
            f"{scenario.source}: field 'driver': run drives an arm over LCM (!TorqueLcm, !PandaLcm, !IiwaLcm, !JacoLcm); this scenario has none (simulate runs it)"
        )
    if args.lcm_url:
        scenario = replace(scenario, driver=dataclasses.replace(scenario.driver, lcm_url=args.lcm_url))
    driver = scenario.driver
    planner = PlanningSubsystem(scenario)
    # A real driver reads a command's utime against its own clock (sct_drake.station.lcm_stamp).
    built = MakeSharedControlDiagram(scenario, planner=planner, sim_driver=False, command_clock="wall")
    log(f"run '{args.scenario}': waiting for the driver's status on {driver.status_channel} ({driver.lcm_url})")
    status_type = message_types(driver)[0]
    first = wait_for_status(built.lcm, driver.status_channel, args.wait, status_type)
    if first is None:
        raise OptionError(
            f"no status on channel {driver.status_channel} of {driver.lcm_url} within {args.wait:g} s: is the driver (or sct-drake sim-driver) running?"
        )
    simulator = Simulator(built.diagram)
    simulator.set_target_realtime_rate(1.0)
    root = simulator.get_mutable_context()
    built.initialize(root, q_robot=status_positions(first, built.handles))
    status_port, supervisor_port = built.diagram.GetOutputPort("status"), built.diagram.GetOutputPort("supervisor")
    last, t = None, 0.0
    try:
        while t < args.duration - 1e-9:
            t = min(t + 0.1, args.duration)
            simulator.AdvanceTo(t)
            status = status_port.Eval(root)
            state = (status["mode"], status["sct_state"], supervisor_port.Eval(root)["holding"])
            if state != last:
                log(f"  t = {t:5.1f} s  {state[0]:<7} {state[1] or '-':<12} supervisor: {state[2]}")
                last = state
            if status["completed"]:
                break
    except KeyboardInterrupt:
        log("run: interrupted")
    result = {
        "scenario": args.scenario,
        "driver": type(driver).__name__,
        "sim_time_s": float(root.get_time()),
        "states": list(status_port.Eval(root)["visited"]),
        "completed": bool(status_port.Eval(root)["completed"]),
        "supervisor": supervisor_port.Eval(root),
        "period_ms": built.diagram.GetSubsystemByName("period_watch").summary(),
    }
    if args.json:
        print(json.dumps(result))
    else:
        held = result["supervisor"]
        print(f"ran {result['sim_time_s']:.1f} s against {result['driver']}: states {' -> '.join(result['states']) or 'none'}")
        print(
            f"supervisor: {held['holds']} hold(s), {held['clipped']} period(s) clipped, {held['estops']} e-stop(s), status stale {held['stale_status_s']:.3f} s"
        )
        if result["period_ms"]:
            print("controller period: p50 {p50} ms, p99 {p99} ms, max {max} ms".format(**result["period_ms"]))
    return 0
