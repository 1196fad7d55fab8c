"""A robot as its vendor ships it: a URDF in its own package directory, with package:// URIs and no
transmissions, loaded through a scenario alone; its mount pose, tool centre point and joint roles
from the scenario; every derived quantity computed from the chain, whatever the joint count."""

import textwrap

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from sct_drake.planning import PlanningSubsystem
from sct_drake.planning.arm_reach import chain_reach
from sct_drake.scene.plant import make_control_plant
from sct_drake.scene.scenario import ScenarioError, load_scenario


def _link(name: str, length: float) -> str:
    return f"""
  <link name="{name}">
    <inertial><origin xyz="0 0 {length / 2}"/><mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial>
    <visual><origin xyz="0 0 {length / 2}"/><geometry><cylinder radius="0.03" length="{length}"/></geometry></visual>
    <collision><origin xyz="0 0 {length / 2}"/><geometry><cylinder radius="0.03" length="{length}"/></geometry></collision>
  </link>"""


def vendor_arm(tmp_path, lengths, *, effort_on_last=True, axes=None) -> str:
    """A vendor package ``acme_description`` holding an n-joint serial arm (revolute joints,
    link i of length lengths[i]), no transmissions; returns the package directory."""
    package = tmp_path / "acme_description"
    (package / "urdf").mkdir(parents=True)
    (package / "package.xml").write_text(
        "<package format='2'><name>acme_description</name><version>1.0.0</version>"
        "<description>test</description><maintainer email='a@b.c'>a</maintainer>"
        "<license>BSD</license></package>"
    )
    axes = axes or ["0 0 1" if i % 2 == 0 else "0 1 0" for i in range(len(lengths))]
    parts = [_link("acme_base", 0.05)]
    parent, offset = "acme_base", 0.05
    for i, length in enumerate(lengths):
        effort = "" if (i == len(lengths) - 1 and not effort_on_last) else ' effort="30"'
        parts.append(_link(f"acme_link_{i}", length))
        parts.append(f"""
  <joint name="acme_joint_{i}" type="revolute">
    <parent link="{parent}"/><child link="acme_link_{i}"/><origin xyz="0 0 {offset}"/><axis xyz="{axes[i]}"/>
    <limit lower="-2.5" upper="2.5"{effort} velocity="1.0"/>
  </joint>""")
        parent, offset = f"acme_link_{i}", length
    parts.append(f"""
  <link name="acme_flange"/>
  <joint name="acme_flange_joint" type="fixed"><parent link="{parent}"/><child link="acme_flange"/><origin xyz="0 0 {offset}"/></joint>""")
    (package / "urdf" / "acme.urdf").write_text("<robot name='acme'>" + "".join(parts) + "\n</robot>\n")
    return package


def scenario_file(tmp_path, package, joints, start, *, robot_extra: str = "", name: str = "acme.yaml") -> str:
    text = (
        textwrap.dedent(f"""\
        robot:
          model: package://acme_description/urdf/acme.urdf
          packages: {{acme_description: {package.name}}}
          base_frame: acme_base
          mount_frame: world
          mount_pose: {{xyz: [0.2, 0.0, 0.5], rpy_deg: [0, 0, 90]}}
          arm_joints: [{", ".join(joints)}]
          end_effector_frame: acme_flange
          end_effector_offset: {{xyz: [0.0, 0.0, 0.1], rpy_deg: [0, 0, 0]}}
          hand_joints: []
          hand_open: []
          hand_closed: []
          hand_squeeze: []
          start_configuration: [{", ".join(str(v) for v in start)}]
        """)
        + robot_extra
        + "virtual_walls: false\nplant_config: {time_step: 0.004}\n"
    )
    path = tmp_path / name
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("lengths", [[0.3, 0.4, 0.35], [0.2, 0.3, 0.3, 0.25, 0.1], [0.25, 0.25, 0.2, 0.2, 0.15, 0.1, 0.08]])
def test_a_vendor_urdf_without_transmissions_loads_from_its_package_with_actuators_and_derived_roles(tmp_path, lengths):
    package = vendor_arm(tmp_path, lengths)
    joints = [f"acme_joint_{i}" for i in range(len(lengths))]
    scenario = load_scenario(scenario_file(tmp_path, package, joints, [0.1] * len(lengths)))
    control = make_control_plant(scenario)
    plant = control.plant
    # An actuator per arm joint, with the URDF's effort limit.
    np.testing.assert_array_equal(control.arm_effort_limits(), 30.0)
    assert plant.num_actuators() == len(lengths)
    # Mount pose and tool centre point from the scenario.
    context = plant.CreateDefaultContext()
    X_base = plant.GetFrameByName("acme_base").CalcPoseInWorld(context)
    assert X_base.IsNearlyEqualTo(RigidTransform(RollPitchYaw(0, 0, np.pi / 2), [0.2, 0.0, 0.5]), 1e-12)
    X_flange = plant.GetFrameByName("acme_flange").CalcPoseInWorld(context)
    X_tcp = control.end_effector_frame.CalcPoseInWorld(context)
    assert X_tcp.IsNearlyEqualTo(X_flange @ RigidTransform([0.0, 0.0, 0.1]), 1e-12)
    # Roles: the shoulder defaults to the first arm joint; no wrist, no mount lever.
    assert control.shoulder_joint.name() == "acme_joint_0" and control.wrist_joints == [] and control.mount_joints == []
    # The reach: the stretched chain from the first joint to the tool centre point.
    assert chain_reach(control) == pytest.approx(sum(lengths) + 0.1, abs=1e-12)
    # The planner builds on it (the joint count is the chain's).
    planner = PlanningSubsystem(scenario)
    assert len(planner.connector.arm()) == len(lengths)


def test_declared_roles_move_the_shoulder_and_unwatch_the_wrist(tmp_path):
    lengths = [0.1, 0.3, 0.3, 0.1, 0.1]
    package = vendor_arm(tmp_path, lengths)
    joints = [f"acme_joint_{i}" for i in range(len(lengths))]
    roles = "  shoulder_joint: acme_joint_1\n  wrist_joints: [acme_joint_3, acme_joint_4]\n  mount_joints: [acme_joint_0]\n"
    path = scenario_file(tmp_path, package, joints, [0.1] * 5, robot_extra=roles)
    control = make_control_plant(load_scenario(str(path)))
    assert control.shoulder_joint.name() == "acme_joint_1"
    assert [j.name() for j in control.wrist_joints] == ["acme_joint_3", "acme_joint_4"]
    assert chain_reach(control) == pytest.approx(0.3 + 0.3 + 0.1 + 0.1 + 0.1, abs=1e-12)
    planner = PlanningSubsystem(load_scenario(str(path)))
    unwatched = {control.plant.GetBodyByName(name).index() for name in ("acme_link_0", "acme_link_3", "acme_link_4")}
    assert unwatched <= planner.connector._not_verified


def test_a_joint_with_neither_actuator_nor_effort_limit_is_an_error_naming_it(tmp_path):
    package = vendor_arm(tmp_path, [0.3, 0.3, 0.3], effort_on_last=False)
    scenario = load_scenario(scenario_file(tmp_path, package, ["acme_joint_0", "acme_joint_1", "acme_joint_2"], [0.0, 0.1, 0.1]))
    with pytest.raises(ScenarioError, match="acme_joint_2.*no actuator and no positive effort limit"):
        make_control_plant(scenario)


@pytest.mark.parametrize(
    "change, message",
    [
        (("packages: {acme_description: acme_description}", "packages: {acme_description: nowhere}"), "robot.packages.acme_description"),
        (("package://acme_description/", "package://other_description/"), "unknown package 'other_description'"),
        (("shoulder_joint: acme_joint_1", "shoulder_joint: acme_joint_9"), "robot.shoulder_joint"),
        (("mount_pose: {xyz: [0.2, 0.0, 0.5]", "mount_pose: {xyz: [2e3, 0.0, 0.5]"), "robot.mount_pose.xyz"),
    ],
)
def test_a_bad_robot_block_is_a_one_line_error_naming_the_field(tmp_path, change, message):
    package = vendor_arm(tmp_path, [0.3, 0.3, 0.3])
    path = scenario_file(
        tmp_path, package, ["acme_joint_0", "acme_joint_1", "acme_joint_2"], [0.0, 0.1, 0.1], robot_extra="  shoulder_joint: acme_joint_1\n"
    )
    text = open(path).read().replace(*change)
    (tmp_path / "bad.yaml").write_text(text)
    with pytest.raises(ScenarioError) as error:
        make_control_plant(load_scenario(str(tmp_path / "bad.yaml")))
    assert message in str(error.value) and "\n" not in str(error.value)


def test_a_goal_beyond_the_whole_arm_is_refused_before_its_path_is_built(tmp_path):
    package = vendor_arm(tmp_path, [0.3, 0.3, 0.3])
    scenario = load_scenario(scenario_file(tmp_path, package, ["acme_joint_0", "acme_joint_1", "acme_joint_2"], [0.0, 0.1, 0.1]))
    connector = PlanningSubsystem(scenario).connector
    X_start = connector.end_effector_pose()
    far = RigidTransform(X_start.rotation(), [1e6, 0.0, 0.0])
    result = connector.connect(X_start, far, connector.arm())
    assert not result.success and result.reason.kind == "unreachable" and len(result.positions) == 0
    assert "beyond the whole arm's reach of 1.00 m" in result.reason.detail


def _mug_with_start_pose(tmp_path, xyz, rpy_deg):
    from sct_drake.scene.scenario import DIAGRAMS_DIR

    lines = []
    for line in (DIAGRAMS_DIR / "mug_table.yaml").read_text().splitlines():
        if line.startswith("  start_configuration:"):
            line = f"  start_pose: {{xyz: {list(xyz)}, rpy_deg: {list(rpy_deg)}}}"
        lines.append(line.replace("package://sct_drake_models", "package://sct_drake_models"))
    path = tmp_path / "mug_start_pose.yaml"
    path.write_text("\n".join(lines) + "\n")
    return load_scenario(str(path))


def test_a_start_pose_is_solved_into_a_collision_free_configuration_at_that_pose(tmp_path):
    from sct_drake.planning import PlanningModel
    from sct_drake.planning.ik import resolve_start_pose

    reference = PlanningModel(load_scenario("mug_table"))
    X = reference.handles.end_effector_frame.CalcPoseInWorld(reference.plant_context)
    rpy = RollPitchYaw(X.rotation()).vector() * 180 / np.pi
    scenario = _mug_with_start_pose(tmp_path, [round(float(v), 4) for v in X.translation()], [round(float(v), 3) for v in rpy])
    resolved = resolve_start_pose(scenario)
    assert len(resolved.robot.start_configuration) == 8 and resolved.robot.start_pose is None
    assert resolve_start_pose(scenario).robot.start_configuration == resolved.robot.start_configuration  # deterministic
    planner = PlanningSubsystem(scenario)  # resolves it too, and checks the start is clear
    X_start = planner.model.handles.end_effector_frame.CalcPoseInWorld(planner.model.plant_context)
    assert np.linalg.norm(X_start.translation() - X.translation()) < 1e-3
    assert planner.plan_from_start().feasible


def test_a_start_pose_out_of_reach_is_a_one_line_error(tmp_path):
    from sct_drake.planning.ik import resolve_start_pose

    scenario = _mug_with_start_pose(tmp_path, [3.0, 0.0, 1.0], [0, 90, 0])
    with pytest.raises(ScenarioError, match="robot.start_pose.*no collision-free configuration"):
        resolve_start_pose(scenario)


def test_a_robot_without_a_hand_is_refused_a_grasping_task_with_reason_no_hand(tmp_path):
    # The shipped mug scenario with the hand's joints left out of the robot block.
    from sct_drake.scene.scenario import DIAGRAMS_DIR

    text = (DIAGRAMS_DIR / "mug_table.yaml").read_text()
    for name in ("hand_joints", "hand_open", "hand_closed", "hand_squeeze"):
        text = "\n".join(f"  {name}: []" if line.startswith(f"  {name}:") else line for line in text.splitlines())
    path = tmp_path / "no_hand.yaml"
    path.write_text(text + "\n")
    result = PlanningSubsystem(load_scenario(str(path))).plan_from_start()
    assert not result.feasible and result.feasibility.failed_step == "A1" and result.reason.kind == "no_hand"


@pytest.mark.parametrize(
    "argv, message",
    [
        (["sweep", "drawer-v", "--scenario", "nowhere_robot"], "unknown scenario 'nowhere_robot'"),
        (["bench", "--scenario-suffix", "_nowhere"], "unknown scenario 'mug_table_nowhere'"),
    ],
)
def test_experiments_on_another_robot_refuse_an_unknown_scenario_before_any_work(argv, message, tmp_path, capsys, monkeypatch):
    from sct_drake.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_the_mug_experiment_names_why_it_does_not_run_on_an_arm_of_another_joint_count():
    from sct_drake.errors import OptionError
    from sct_drake.experiments.table1.trial import mug_specs

    with pytest.raises(OptionError, match="near-limit start .* 7 arm joints"):
        mug_specs(2, 0, scenario="mug_table_jaco2")


def test_the_bench_runs_a_task_on_the_jaco2_with_the_suffix():
    from sct_drake.experiments.table2.bench import run_bench

    report = run_bench(1, tasks=["mug"], baseline=False, scenario_suffix="_jaco2", max_draws=8)
    assert report["settings"]["scenarios"] == {"mug": "mug_table_jaco2"} and report["draws"]["mug"]["scenario"] == "mug_table_jaco2"


def _mesh_arm(tmp_path, *, broken: bool = False):
    """A vendor package whose links carry STL collision and DAE visual meshes (package:// URIs),
    no transmissions."""
    import trimesh

    package = vendor_arm(tmp_path, [0.3, 0.3, 0.3])
    meshes = package / "meshes"
    meshes.mkdir()
    link = trimesh.creation.cylinder(radius=0.03, height=0.3, sections=16)
    link.apply_translation([0.0, 0.0, 0.15])
    (meshes / "link.stl").write_bytes(b"solid garbage\nnot a facet\n" if broken else link.export(file_type="stl"))
    (meshes / "link.dae").write_bytes(link.export(file_type="dae"))
    urdf = package / "urdf" / "acme.urdf"
    text = urdf.read_text()
    for i in range(3):
        old = f'<link name="acme_link_{i}">'
        start = text.index(old)
        end = text.index("</link>", start)
        body = (
            f'{old}\n    <inertial><origin xyz="0 0 0.15"/><mass value="1.0"/>'
            f'<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial>\n'
            f'    <visual><geometry><mesh filename="package://acme_description/meshes/link.dae"/></geometry></visual>\n'
            f'    <collision><geometry><mesh filename="package://acme_description/meshes/link.stl"/></geometry></collision>\n  '
        )
        text = text[:start] + body + text[end:]
    urdf.write_text(text)
    return package


def test_a_vendor_urdf_with_stl_and_dae_meshes_loads_through_a_scenario_alone_and_converts_once(tmp_path, monkeypatch, caplog, capfd):
    import logging

    from pydrake.geometry import Role

    from sct_drake.planning import PlanningModel

    monkeypatch.setenv("SCT_DRAKE_CACHE", str(tmp_path / "cache"))
    package = _mesh_arm(tmp_path)
    caplog.set_level(logging.DEBUG, logger="trimesh")
    caplog.clear()  # what making the test meshes logged
    original = (package / "meshes" / "link.stl").read_bytes()
    scenario = load_scenario(scenario_file(tmp_path, package, ["acme_joint_0", "acme_joint_1", "acme_joint_2"], [0.0, 0.1, 0.1]))
    model = PlanningModel(scenario)
    inspector = model.scene_graph.model_inspector()
    plant = model.plant
    for i in range(3):
        frame = plant.GetBodyFrameIdOrThrow(plant.GetBodyByName(f"acme_link_{i}").index())
        assert inspector.NumGeometriesForFrameWithRole(frame, Role.kProximity) == 1
        assert inspector.NumGeometriesForFrameWithRole(frame, Role.kIllustration) == 1
    converted = sorted((tmp_path / "cache" / "meshes").glob("*.obj"))
    assert len(converted) == 2  # the STL and the DAE, each once
    # trimesh's notes on the optional steps it skipped (tracebacks without scipy) are not shown,
    # and its logger is left as it was.
    assert not [record for record in caplog.records if record.name.startswith("trimesh")]
    assert logging.getLogger("trimesh").level == logging.DEBUG
    progress = [line for line in capfd.readouterr().err.splitlines() if "meshes once into the cache" in line]
    assert len(progress) == 2 and progress[-1].startswith("sct-drake: converting") and " 2/2 " in progress[-1]  # each mesh said once
    assert all(" vn " not in line and not line.startswith("vn ") for line in converted[0].read_text().splitlines())  # no normals: fast
    stamps = [path.stat().st_mtime_ns for path in converted]
    PlanningModel(scenario)  # a second load reads the cache
    assert "meshes once into the cache" not in capfd.readouterr().err
    assert [path.stat().st_mtime_ns for path in converted] == stamps
    assert (package / "meshes" / "link.stl").read_bytes() == original  # never converted in place
    np.testing.assert_array_equal(make_control_plant(scenario).arm_effort_limits(), 30.0)


def test_an_unreadable_mesh_is_a_one_line_error_naming_it(tmp_path, monkeypatch):
    from sct_drake.errors import SctDrakeError

    monkeypatch.setenv("SCT_DRAKE_CACHE", str(tmp_path / "cache"))
    package = _mesh_arm(tmp_path, broken=True)
    scenario = load_scenario(scenario_file(tmp_path, package, ["acme_joint_0", "acme_joint_1", "acme_joint_2"], [0.0, 0.1, 0.1]))
    with pytest.raises(SctDrakeError) as error:
        make_control_plant(scenario)
    assert "link.stl" in str(error.value) and "\n" not in str(error.value)


@pytest.mark.parametrize("order", [(0, 1), (1, 0)])
def test_the_shoulder_grid_is_the_shoulder_placed_at_every_pair_of_mount_joint_values_whatever_their_order(tmp_path, order):
    from sct_drake.planning.arm_reach import SHOULDER_GRID, ShoulderReach, joint_box
    from sct_drake.planning.model import PlanningModel

    # Both mount joints move the shoulder (the second tilts the link below it about y, the first
    # turns that about z); listed root to tip the grid is composed, swapped it is placed point by point.
    package = vendor_arm(tmp_path, [0.1, 0.3, 0.3, 0.2])
    joints = [f"acme_joint_{i}" for i in (*order, 2, 3)]
    roles = "  shoulder_joint: acme_joint_2\n  mount_joints: [acme_joint_0, acme_joint_1]\n"
    model = PlanningModel(load_scenario(scenario_file(tmp_path, package, joints, [0.0, 0.4, 0.1, 0.1], robot_extra=roles)))
    handles = model.handles
    reach = ShoulderReach(handles)
    lower, upper = joint_box(handles)
    grids = [np.linspace(lower[k], upper[k], SHOULDER_GRID) for k in range(2)]
    context = model.plant.CreateDefaultContext()
    expected = []
    for second in grids[1]:
        for first in grids[0]:  # np.meshgrid's order: the first joint varies fastest
            q = model.plant.GetDefaultPositions()
            q[handles.arm_position_indices[:2]] = [first, second]
            model.plant.SetPositions(context, q)
            expected.append(handles.shoulder_joint.frame_on_child().CalcPoseInWorld(context).translation())
    expected = np.array(expected)
    assert np.ptp(expected, axis=0).max() > 0.1  # the grid spans the shoulder's places
    np.testing.assert_allclose(reach.positions, expected, atol=1e-12)


def test_ros_safety_controllers_are_dropped_from_the_cached_copy_and_said():
    from xml.etree import ElementTree

    from sct_drake.scene.vendor_urdf import normalize

    root = ElementTree.fromstring(
        '<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/><safety_controller soft_lower_limit="-0.9" soft_upper_limit="0.9" k_position="1" k_velocity="1"/>'
        "</joint></robot>"
    )
    changes = normalize(root)
    assert root.find("joint/safety_controller") is None and root.find("joint/limit") is not None
    assert any("safety_controller" in change for change in changes)
