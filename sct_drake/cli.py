"""The ``sct-drake`` command line: the registry of its commands, the parser, and ``main``.

Every command is a module with ``add_arguments(parser)`` (its options, and ``run`` as the parser's
default) and ``run(args) -> int``; :data:`COMMANDS` names the module of each. A command module
imports its heavy parts inside ``run``, so building the parser stays light.

Every subcommand has ``--help``. Exit status 0 on a completed run, 2 on bad input with a one-line
error naming the problem (never a traceback for a user mistake: argparse's usage errors and any
:class:`~sct_drake.errors.SctDrakeError` a subcommand raises; an output that cannot be written,
stdout full or closed or a full disk, is one line and status 2 too; any other exception is a bug
and keeps its traceback). Logs go to stderr; ``--json`` prints one JSON object on stdout.
"""

from __future__ import annotations

import argparse
import sys

from sct_drake.apps.arguments import task_of
from sct_drake.errors import SctDrakeError

__all__ = ["COMMANDS", "EXIT_BAD_INPUT", "build_parser", "error_line", "main", "task_of"]

EXIT_BAD_INPUT = 2

#: command name -> (its module, its one-line help), in the order ``sct-drake --help`` lists them.
COMMANDS = {
    "demo": ("sct_drake.apps.demo_command", "the main job: the mug story and the refusal of Fig. 5, with Meshcat replays"),
    "model": ("sct_drake.apps.model_command", "model summary of a scenario (DOFs, joint limits, objects) and a posture hold"),
    "check": ("sct_drake.apps.check_command", "feasibility (A1-A2) and refinement (B3-B4) from a scenario's start"),
    "simulate": ("sct_drake.apps.simulate_command", "closed-loop simulation in which the Automaton drives the joystick"),
    "teleop": ("sct_drake.apps.teleop", "interactive shared control in the browser (keyboard and gamepad)"),
    "diagram": ("sct_drake.apps.diagram_command", "write the shared-control diagram's Graphviz as diagrams/<scenario>.svg"),
    "bench": ("sct_drake.apps.bench_command", "computation times of A1-B5 (Table II) and the Drake baseline"),
    "sweep": ("sct_drake.apps.sweep_command", "activation sweeps: prediction vs ground truth (Table I, Fig. 8, Fig. 9)"),
    "crossings": ("sct_drake.experiments.beyond.crossings", "randomized forearm crossings of the mug approach, with and without re-checks"),
    "study": ("sct_drake.experiments.study.study", "simulated users with impaired input: no shared control, SCTs by distance, the framework"),
    "reachability": ("sct_drake.apps.reachability_command", "build (once, cached) and describe the robot's reachability map"),
    "setup": ("sct_drake.apps.setup_command", "derive a robot block (or, with --scene, a scenario) from a vendor's arm-and-hand model"),
    "run": ("sct_drake.apps.run_command", "drive an arm over LCM (the scenario's driver block), at real time"),
    "sim-driver": ("sct_drake.apps.sim_driver_command", "the scenario's plant behind its LCM driver's messages, at real time"),
    "replay": ("sct_drake.apps.replay_command", "an LCM log of a run as a Meshcat replay, its driver streams decoded"),
}


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors: one line, status 2
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser of the commands in :data:`COMMANDS`, each module imported here, not before.
    ``only``: the command about to run; the others are listed with their help but their modules
    (and what those import: the planner, Drake's plant) are not loaded."""
    parser = _ArgumentParser(prog="sct-drake", description="Shared Control Templates with feasibility checks, on Drake.")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_ArgumentParser)
    for name, (module, help_text) in COMMANDS.items():
        subparser = commands.add_parser(name, help=help_text)
        if only is None or name == only:
            # __import__, not importlib.import_module: ``python -X importtime`` reports only the former
            __import__(module, fromlist=["add_arguments"]).add_arguments(subparser)
    return parser


def _command_of(argv: list[str]) -> str | None:
    """The command ``argv`` names (its first argument that is not an option), if it is one."""
    first = next((arg for arg in argv if not arg.startswith("-")), None)
    return first if first in COMMANDS else None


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
            argv = sys.argv[1:] if argv is None else list(argv)
            command = _command_of(argv)
            args = build_parser(only=command or "").parse_args(argv)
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
