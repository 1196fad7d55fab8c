"""The command line: the demo runs and bad input is one line with exit status 2."""

import json
import subprocess
import sys

import pytest

from sct_drake.apps import demo_command
from sct_drake.cli import main
from sct_drake.errors import OptionError, SctDrakeError
from sct_drake.scene.scenario import ScenarioError


def test_model_prints_the_summary_and_holds_the_start_posture(capsys):
    assert main(["model", "mug_table", "--duration", "0.5", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["robot_dofs"] == 8 and summary["hand_dofs"] == 3
    assert len(summary["arm_joints"]) == 8
    assert {o["id"] for o in summary["objects"]} == {"table", "mug"}
    assert summary["end_effector_drift_m"] < 0.01


@pytest.mark.slow
def test_every_subcommand_has_help():
    for command in ("demo", "model", "check", "simulate", "teleop", "diagram", "bench", "sweep", "crossings"):
        run = subprocess.run([sys.executable, "-m", "sct_drake.cli", command, "--help"], capture_output=True, text=True)
        assert run.returncode == 0 and "usage: sct-drake " + command in run.stdout


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["model", "kitchen"], "unknown scenario 'kitchen'"),
        (["simulate", "missing.yaml"], "scenario file not found: missing.yaml"),
        (["model", "--duration", "abc"], "invalid float value"),
    ],
)
@pytest.mark.slow
def test_bad_input_is_one_line_and_exit_status_2(arguments, message):
    run = subprocess.run([sys.executable, "-m", "sct_drake.cli", *arguments], capture_output=True, text=True)
    assert run.returncode == 2
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in run.stderr


def test_malformed_scenario_file_is_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("robot:\n  model: package://sct_drake_models/edan/edan.urdf\ncolour: red\n")
    run = subprocess.run([sys.executable, "-m", "sct_drake.cli", "model", str(bad)], capture_output=True, text=True)
    assert run.returncode == 2
    assert run.stderr.strip().count("\n") == 0 and "bad.yaml" in run.stderr and "colour" in run.stderr


@pytest.mark.parametrize(
    "error",
    [
        SctDrakeError("Graphviz 'dot' is not installed"),
        OptionError("--out 'x' is a file, not a directory"),
        ScenarioError("bad.yaml: unknown field 'colour'"),
        OptionError("a message\nthat spans\n  three lines"),
    ],
)
def test_a_user_mistake_inside_a_subcommand_is_one_stderr_line_and_exit_2(monkeypatch, capsys, error):
    def fail(args):
        print("started", file=sys.stderr)
        raise error

    monkeypatch.setattr(demo_command, "run", fail)  # build_parser() binds the subcommands when main() runs
    assert main(["demo"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.splitlines() == ["started", "sct-drake: error: " + " ".join(str(error).replace("\n", " ").split())]


def test_a_bug_inside_a_subcommand_keeps_its_traceback(monkeypatch):
    def fail(args):
        raise KeyError("not a user mistake")

    monkeypatch.setattr(demo_command, "run", fail)
    with pytest.raises(KeyError, match="not a user mistake"):
        main(["demo"])


def test_the_sweep_parser_knows_the_sweep_experiments_and_their_default_trials():
    from sct_drake.apps import sweep_command
    from sct_drake.experiments.table1 import sweep

    assert sweep_command.SWEEP_EXPERIMENTS == sweep.EXPERIMENTS
    assert sweep_command.SWEEP_DEFAULT_TRIALS == sweep.DEFAULT_TRIALS


def test_sweep_out_that_is_a_file_exits_2_naming_the_path(tmp_path):
    target = tmp_path / "results.txt"
    target.write_text("not a directory")
    run = subprocess.run([sys.executable, "-m", "sct_drake.cli", "sweep", "mug", "--out", str(target)], capture_output=True, text=True)
    assert run.returncode == 2 and run.stdout == "" and "Traceback" not in run.stderr
    assert run.stderr.splitlines() == [f"sct-drake: error: --out '{target}' is a file, not a directory"]


@pytest.mark.parametrize("argv", [["--help"], ["sweep", "--help"], ["demo", "--help"]])
def test_help_loads_only_the_named_commands_module_and_not_drake(argv):
    import subprocess
    import sys

    code = (
        "import sys, contextlib, io\n"
        "from sct_drake.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n"
        f"        main({argv!r})\n"
        "    except SystemExit:\n"
        "        pass\n"
        "print(sorted(m for m in sys.modules if m.startswith(('pydrake', 'sct_drake.planning', 'sct_drake.station'))))\n"
    )
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert loaded == "[]", loaded


def test_check_prints_the_free_bounds_with_their_units_and_the_samples_it_used(capsys):
    from sct_drake.cli import main

    assert main(["check", "mug_table", "--samples", "6"]) == 0
    out = capsys.readouterr().out
    assert "from the entry and 6 roadmap sample(s) (--samples 6)" in out
    lines = out.splitlines()
    z = next(line for line in lines if line.strip().startswith("z "))
    yaw = next(line for line in lines if line.strip().startswith("yaw "))
    assert z.count(" m") == 2 and "->" in z  # template -> refined, in metres
    assert "rad (" in yaw and "deg)" in yaw
    assert any(line.strip() == "fixed: x 0, y 0, roll 0, pitch 0 (m, rad)" for line in lines)
    assert not any(line.strip().startswith(("x ", "roll ")) for line in lines)  # fixed rows are not listed one by one
