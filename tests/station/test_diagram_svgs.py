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


def test_the_shared_control_level_shows_the_projects_systems_with_the_plant_as_one_box():
    source, _ = diagram_svg("mug_table", "shared-control")
    nodes = re.findall(r'^  "([^"]+)" \[label=', source, flags=re.MULTILINE)
    assert "plant" in nodes and "scene_graph" not in nodes  # the plant and its scene graph: one box
    for system in ("joystick", "shared_control", "interpolator", "impedance_controller", "hand_controller", "planning"):
        assert system in nodes, system
    assert len(nodes) < 15  # a top-level view, not Drake's every port
    assert '"shared_control" -> "planning" [style=dashed' in source  # the planning subsystem is called, not wired
    assert '"plant" -> "shared_control"' in source and "state" in source


@pytest.mark.slow
def test_committed_shared_control_svg_matches_the_current_diagram():
    svg = DIAGRAMS_DIR / "mug_table_shared_control.svg"
    recorded = re.search(r"sct-drake diagram source sha256: ([0-9a-f]{64})", svg.read_text())
    assert recorded and recorded.group(1) == diagram_svg("mug_table", "shared-control")[1], (
        "stale: run `sct-drake diagram mug_table --level shared-control`"
    )
