"""The committed diagram SVGs are those `sct-drake diagram` writes for today's code."""

import re

import pytest

from sct_drake.apps.diagram_command import diagram_svg
from sct_drake.scene.scenario import DIAGRAMS_DIR, available_scenarios


@pytest.mark.slow
@pytest.mark.parametrize("name", available_scenarios())
def test_committed_diagram_svg_matches_the_current_diagram(name):
    svg = DIAGRAMS_DIR / f"{name}.svg"
    assert svg.is_file(), f"run: sct-drake diagram {name}"
    recorded = re.search(r"sct-drake diagram source sha256: ([0-9a-f]{64})", svg.read_text())
    assert recorded, f"{svg} was not written by sct-drake diagram"
    _, digest = diagram_svg(name)
    assert recorded.group(1) == digest, f"{svg} is stale: run `sct-drake diagram {name}`"


def test_diagram_source_names_every_leaf_system_of_the_card():
    source, _ = diagram_svg("mug_table")
    for system in ("joystick", "shared_control", "interpolator", "impedance_controller", "hand_controller", "plant", "scene_graph"):
        assert f"name={system}" in source
