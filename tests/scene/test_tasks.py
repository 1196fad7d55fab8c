"""Task templates (data files) and the object database."""

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from sct_drake.scene import tasks
from sct_drake.scene.scenario import available_scenarios, load_scenario

SHIPPED = ["mug", "container", "drawer_h", "drawer_v"]


def _positions(template_name, X_0w, b):
    return [X.translation() for X in tasks.template(template_name).tsr(X_0w).poses(np.asarray(b, dtype=float))]


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_template_loads_with_entry_first_and_guidance_state_first(name):
    template = tasks.template(name)
    assert template.via_points[0].name == "entry"
    assert template.states[0].constraint == "guidance"
    assert template.position_tolerance == 0.02 and template.rotation_tolerance == 0.15
    assert template.activation_distance > 0


def test_container_via_points_match_hand_worked_poses():
    # Container at (1, -0.5, 0.75); w' raised 0.10 and turned by yaw 90 deg: its x is world +y.
    X_0w = RigidTransform([1.0, -0.5, 0.75])
    positions = _positions("container", X_0w, [0, 0, 0.10, 0, 0, math.pi / 2])
    expected = [[1.0, -0.65, 0.85], [1.0, -0.58, 0.85], [1.0, -0.50, 0.85], [1.0, -0.50, 0.95]]
    np.testing.assert_allclose(positions, expected, atol=1e-12)
    entry = tasks.template("container").tsr(X_0w).poses([0, 0, 0.10, 0, 0, math.pi / 2])[0]
    np.testing.assert_allclose(entry.rotation().col(2), [0, 1, 0], atol=1e-12)  # approach towards the object
    np.testing.assert_allclose(entry.rotation().col(1), [0, 0, 1], atol=1e-12)  # EE y up


def test_container_template_lets_the_yaw_go_all_the_way_round_and_fixes_roll_and_pitch():
    bounds = tasks.template("container").bounds
    np.testing.assert_allclose(bounds[5], [-2 * math.pi, 2 * math.pi])
    np.testing.assert_allclose(bounds[3:5], 0.0)
    assert bounds[2, 0] < bounds[2, 1]


def test_mug_via_points_on_a_turned_mug_match_hand_worked_poses():
    # Mug turned by 180 deg about z at (1, 0, 0.7): w' x is world -x, so the hand comes from +x.
    X_0w = RigidTransform(RotationMatrix.MakeZRotation(math.pi), [1.0, 0.0, 0.7])
    positions = _positions("mug", X_0w, [0, 0, 0.05, 0, 0, 0])
    expected = [[1.15, 0, 0.75], [1.08, 0, 0.75], [1.0, 0, 0.75], [1.0, 0, 0.85]]
    np.testing.assert_allclose(positions, expected, atol=1e-12)


def test_drawer_h_via_points_match_hand_worked_poses():
    X_0w = RigidTransform([0.9, -0.4, 0.64])  # the handle frame, x into the cabinet
    positions = _positions("drawer_h", X_0w, [0, 0.05, 0, 0, 0, 0])
    expected = [[0.75, -0.35, 0.64], [0.82, -0.35, 0.64], [0.90, -0.35, 0.64], [0.70, -0.35, 0.64], [0.60, -0.35, 0.64]]
    np.testing.assert_allclose(positions, expected, atol=1e-12)
    grasp = tasks.template("drawer_h").tsr(X_0w).poses([0, 0.05, 0, 0, 0, 0])[2]
    np.testing.assert_allclose(grasp.rotation().col(0), [0, 0, 1], atol=1e-12)  # fingers close vertically
    # Only y (along the handle) is free (eq. 6).
    bounds = tasks.template("drawer_h").bounds
    assert np.count_nonzero(bounds[:, 1] - bounds[:, 0]) == 1 and bounds[1, 1] > bounds[1, 0]


def test_drawer_v_via_points_match_hand_worked_poses_and_the_region_is_at_most_0_3_m():
    X_0w = RigidTransform([1.0, -0.45, 0.85])
    positions = _positions("drawer_v", X_0w, [0, 0, -0.10, 0, 0, 0])
    expected = [[0.85, -0.45, 0.75], [0.92, -0.45, 0.75], [1.0, -0.45, 0.75], [0.85, -0.45, 0.75]]
    np.testing.assert_allclose(positions, expected, atol=1e-12)
    bounds = tasks.template("drawer_v").bounds
    assert bounds[2, 1] - bounds[2, 0] <= 0.3 + 1e-12


def test_drawer_h_chain_is_grasp_pull_release_retreat():
    names = [via.name for via in tasks.template("drawer_h").via_points]
    assert names == ["entry", "pre_grasp", "grasp", "open", "post_release"]
    states = [(s.name, s.hand, s.until) for s in tasks.template("drawer_h").states]
    assert ("close_hand", "closed", "hand_closed") in states and ("release", "open", "hand_open") in states


def test_object_classes_inherit_the_template_of_their_nearest_ancestor():
    assert tasks.template_for_class("mug").name == "mug"
    assert tasks.template_for_class("cylindrical_container").name == "container"
    assert tasks.template_for_class("drawer_vertical").name == "drawer_v"
    assert tasks.template_for_class("table") is None
    assert tasks.class_ancestry("mug") == ["mug", "cylindrical_container", "object"]
    with pytest.raises(ValueError, match="teapot"):
        tasks.class_ancestry("teapot")


@pytest.mark.parametrize("name", available_scenarios())
def test_every_object_of_every_scenario_gets_the_template_of_its_class(name, planning_models):
    model = planning_models(name)
    found = model.tasks()
    for item in load_scenario(name).objects:
        expected = tasks.template_for_class(item.object_class)
        if expected is None:
            assert item.id not in found
            continue
        task = found[item.id]
        assert task.template is expected
        # Placed at the object's pose: w is the object's named frame.
        X_0w = model.handles.frame_pose(model.plant_context, item.id, expected.object_frame)
        np.testing.assert_allclose(task.tsr.X_0w.GetAsMatrix4(), X_0w.GetAsMatrix4())
    assert found, "every scenario has a task"


def _shipped_text(name="container"):
    return (tasks.TEMPLATES_DIR / f"{name}.yaml").read_text()


@pytest.mark.parametrize(
    "old, new, field",
    [
        ("z: [0.07, 0.18]", "z: [0.18, 0.07]", r"bounds.z': min 0.18 > max 0.07"),
        ("z: [0.07, 0.18]", "z: [.nan, 0.18]", r"bounds.z': holds a value that is not finite"),
        ("z: [0.07, 0.18]", "z: [0.07, 0.18, 0.2]", r"bounds.z': expected 2 numbers"),
        ("xyz: [-0.15, 0.0, 0.0]", "xyz: [-0.15, 0.0]", r"via_points\[0\].xyz': expected 3 numbers"),
        ("to_via: pre_grasp, hand: open", "to_via: pregrasp, hand: open", r"states\[1\].to_via': unknown frame 'pregrasp'"),
        ("constraint: region, from_via: entry", "constraint: wall, from_via: entry", r"states\[1\].constraint': unknown constraint 'wall'"),
        ("activation_distance_m: 0.25", "activation_distance_m: -1", r"activation_distance_m': must be positive"),
    ],
)
def test_malformed_template_names_the_file_and_the_field(old, new, field):
    text = _shipped_text()
    assert old in text
    with pytest.raises(ValueError, match=r"broken.yaml: field '" + field):
        tasks.parse_template(text.replace(old, new, 1), source="broken.yaml")


def test_template_with_an_empty_chain_is_refused():
    text = _shipped_text()
    start, end = text.index("via_points:"), text.index("states:")
    with pytest.raises(ValueError, match=r"broken.yaml: field 'via_points': the chain of offsets is empty"):
        tasks.parse_template(text[:start] + "via_points: []\n" + text[end:], source="broken.yaml")


def test_template_with_an_unknown_field_is_refused():
    with pytest.raises(ValueError, match=r"broken.yaml: .*'colour'"):
        tasks.parse_template(_shipped_text() + "colour: red\n", source="broken.yaml")


def test_missing_template_file_is_named(tmp_path):
    with pytest.raises(ValueError, match="task template not found: .*nothing.yaml"):
        tasks.load_template(tmp_path / "nothing.yaml")


@pytest.mark.parametrize("name", ["mug", "container"])
def test_a_lift_task_carries_its_object_from_the_grasp_to_the_post_grasp(name):
    template = tasks.template(name)
    assert template.carried() == (template.via_index("grasp"), frozenset({template.via_index("post_grasp")}))


@pytest.mark.parametrize("name", ["drawer_h", "drawer_v"])
def test_a_drawer_task_carries_nothing(name):
    assert tasks.template(name).carried() is None
