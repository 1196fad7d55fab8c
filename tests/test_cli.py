"""The command line: the demo runs and bad input is one line with exit status 2."""

import json
import subprocess
import sys

import pytest

from sct_drake.cli import main


def test_demo_prints_a_model_summary_and_writes_a_meshcat_replay(tmp_path, capsys):
    html = tmp_path / "replay.html"
    assert main(["demo", "--html", str(html), "--duration", "0.5", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["robot_dofs"] == 8 and summary["hand_dofs"] == 3
    assert len(summary["arm_joints"]) == 8
    assert {o["id"] for o in summary["objects"]} == {"table", "mug"}
    assert summary["end_effector_drift_m"] < 0.01
    text = html.read_text()
    assert "<html" in text.lower() and "meshcat" in text.lower() and len(text) > 100_000


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["demo", "--scenario", "kitchen"], "unknown scenario 'kitchen'"),
        (["demo", "--scenario", "missing.yaml"], "scenario file not found: missing.yaml"),
        (["demo", "--duration", "abc"], "invalid float value"),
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
    run = subprocess.run([sys.executable, "-m", "sct_drake.cli", "demo", "--scenario", str(bad)], capture_output=True, text=True)
    assert run.returncode == 2
    assert run.stderr.strip().count("\n") == 0 and "bad.yaml" in run.stderr and "colour" in run.stderr
