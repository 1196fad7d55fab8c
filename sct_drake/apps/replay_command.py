"""``sct-drake replay``: an LCM log of a run (``simulate --through-lcm --lcm-log``, or ``lcm-logger``
beside ``sct-drake run``) turned into the Meshcat replay ``simulate --html`` writes, the robot at
the positions its driver's status gives; with ``--json`` the driver's streams decoded (rates, joint
counts, and a joint-velocity arm's commands against the supervisor's limits)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from sct_drake.apps import arguments
from sct_drake.apps.output import log


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("log", help="the LCM log (LCM's log format)")
    parser.add_argument(
        "--scenario",
        required=True,
        help="the scenario of the run (its robot, scene and driver block: the channels and message types; !TorqueLcm where it names none)",
    )
    parser.add_argument("--html", type=arguments.output_file, help="write the Meshcat replay here (default: LOG with .html)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.set_defaults(run=run)
    return parser


def run(args) -> int:
    from sct_drake.scene.scenario import load_scenario
    from sct_drake.station.log_replay import log_report, read_events, write_replay

    scenario = load_scenario(args.scenario)
    events = read_events(args.log)
    report, statuses = log_report(events, scenario, path=args.log)
    html = Path(args.html) if args.html else Path(args.log).with_suffix(".html")
    if not args.html:
        arguments.output_file(str(html))  # checked writable before the replay is built
    log(f"replay '{args.log}': {report['status']['messages']} status messages on {report['status']['channel']}")
    replay = write_replay(scenario, statuses, html)
    log(f"replay written to {html}")
    result = {"log": str(args.log), "scenario": args.scenario, "html": str(html), **replay, **report}
    if args.json:
        print(json.dumps(result))
        return 0
    status, command = result["status"], result["command"]
    print(f"{result['frames']} frames over {result['duration_s']:.2f} s written to {html}")
    print(
        f"status: {status['messages']} messages at {status['rate_hz']} Hz (driver {result['driver_rate_hz']} Hz), num_joints {status['num_joints']}"
    )
    if command:
        print(f"command: {command['messages']} messages at {command['rate_hz']} Hz")
    if "limits" in result:
        limits = result["limits"]
        print(
            f"commands outside the supervisor's limits: {limits['outside_limits']} of {limits['commands']} (largest ratios: speed "
            f"{limits['max_speed_ratio']:.2f}, acceleration {limits['max_acceleration_ratio']:.2f}, TCP {limits['max_tcp_ratio']:.2f})"
        )
    return 0
