"""`sct-drake teleop`: it serves Meshcat over HTTP, and keyboard keys move the end-effector."""

import re
import subprocess
import sys
import time
import urllib.request

import numpy as np
import pytest
from pydrake.geometry import Meshcat, MeshcatParams

from meshcat_input import press_key
from sct_drake.scenario import load_scenario
from sct_drake.teleop import make_teleop


@pytest.mark.slow
def test_teleop_prints_its_url_and_answers_http_there():
    process = subprocess.Popen([sys.executable, "-m", "sct_drake.cli", "teleop", "mug_table", "--duration", "60"],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        url = None
        deadline = time.monotonic() + 120
        while url is None and time.monotonic() < deadline:
            line = process.stdout.readline()
            if not line:
                break
            match = re.search(r"open (http://\S+) in a browser", line)
            url = match.group(1) if match else None
        assert url, "teleop printed no URL"
        with urllib.request.urlopen(url, timeout=10) as response:
            assert response.status == 200
            assert b"meshcat" in response.read().lower()
    finally:
        process.terminate()
        process.wait(timeout=30)


def test_keyboard_keys_move_the_end_effector():
    meshcat = Meshcat(MeshcatParams(port=0))
    built, simulator = make_teleop(load_scenario("container_sideboard"), meshcat)  # refused: stays in default mode
    context = simulator.get_mutable_context()
    plant_context = built.handles.plant.GetMyContextFromRoot(context)
    frame = built.handles.end_effector_frame
    simulator.AdvanceTo(0.5)
    start = frame.CalcPoseInWorld(plant_context).translation()
    for _ in range(8):  # "S" held: axis 0 backward, -x in translation mode
        press_key(meshcat, "KeyS")
        simulator.AdvanceTo(context.get_time() + 0.25)
    simulator.AdvanceTo(context.get_time() + 1.0)
    moved = frame.CalcPoseInWorld(plant_context).translation() - start
    assert moved[0] < -0.08, moved  # the EE went back
    assert np.linalg.norm(moved[1:]) < 0.03
