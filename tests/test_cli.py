"""The command line: the demo runs and bad input is one line with exit status 2."""

import json
import subprocess
import sys

import pytest

from sct_drake.cli import main


def test_model_prints_the_summary_and_holds_the_start_posture(capsys):
    assert main(["model", "mug_table", "--duration", "0.5", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["robot_dofs"] == 8 and summary["hand_dofs"] == 3
    assert len(summary["arm_joints"]) == 8
    assert {o["id"] for o in summary["objects"]} == {"table", "mug"}
    assert summary["end_effector_drift_m"] < 0.01


def test_every_subcommand_has_help():
    for command in ("demo", "model", "check", "simulate", "teleop", "diagram", "bench", "sweep"):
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
