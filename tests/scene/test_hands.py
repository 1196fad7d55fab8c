"""Hands of any kind: prismatic fingers (forces in N, gains in N/m), a finger that <mimic>s another,
a grasp that is real only if the fingers closed (an object wedged in the open hand is no success),
an object wider than the hand opens refused before activation (hand_aperture), and default gains
scaled from the robot's own efforts, lengths and inertia.

The test robot ``tests/data/acme_gripper`` is a parallel gripper on a vertical lift (one arm
joint), shipped as a vendor would: its own package, no transmissions."""

import textwrap
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from sct_drake.apps.outcome import MIN_GRASP_CLOSURE, grasp_closure, grasp_is_real, hand_normal_force, lift_succeeded
from sct_drake.control.gains import REFERENCE_ERROR_M, finger_gains_for, impedance_gains_for
from sct_drake.planning import PlanningModel, PlanningSubsystem
from sct_drake.planning.grasp import aperture_reason, grasp_via_index, hand_aperture
from sct_drake.scene.plant import add_scene, make_control_plant
from sct_drake.scene.scenario import DIAGRAMS_DIR, MODELS_DIR, ScenarioError, load_scenario
from sct_drake.scene.settings import HandGains, ImpedanceGains
from sct_drake.systems.actuation import RobotActuation
from sct_drake.systems.hand import HandController

GRIPPER = Path(__file__).resolve().parent.parent / "data" / "acme_gripper"
#: The pads' inner faces are 0.10 m apart on the open gripper, each finger travels 0.045 m.
OPEN_GAP_M = 0.10
TRAVEL_M = 0.045
#: The gripper's base, welded to the world here; the tool centre point sits 0.04 m below it.
BASE_Z = 0.5
TCP_Z = BASE_Z - 0.04
LIFT_M = 0.08


def _block(tmp_path, name: str, width: float, z: float, *, fixed: bool = False, depth: float = 0.04, height: float = 0.06) -> str:
    """An SDF box ``width`` along x (the closing direction), its centre at height ``z``; a free
    one is a ball of diameter ``width`` (two point contacts through its centre hold it without
    the pivoting that a box's corner contacts allow)."""
    path = tmp_path / f"{name}.sdf"
    shape = f"<box><size>{width} {depth} {height}</size></box>" if fixed else f"<sphere><radius>{width / 2}</radius></sphere>"
    inertial = (
        ""
        if fixed
        else (
            "<inertial><mass>0.1</mass><inertia><ixx>5e-5</ixx><iyy>5e-5</iyy><izz>5e-5</izz>"
            "<ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>"
        )
    )
    path.write_text(f"""<?xml version="1.0"?>
<sdf version="1.9"><model name="{name}"><link name="{name}">{inertial}
  <visual name="v"><geometry>{shape}</geometry></visual>
  <collision name="c"><geometry>{shape}</geometry>
    <surface><friction><ode><mu>1.0</mu><mu2>1.0</mu2></ode></friction></surface></collision>
</link><frame name="task_frame" attached_to="{name}"/></model></sdf>
""")
    return str(path)


def gripper_scenario(tmp_path, *, mimic: bool = False, block_width: float = 0.06, pedestal: bool = True, extra: str = ""):
    """The gripper, fingers open around a free ball ``block_width`` across centred on the tool
    centre point (resting on a narrow pedestal, or with ``pedestal=False`` held only by the
    fingers)."""
    block_height = block_width
    block = _block(tmp_path, "block", block_width, TCP_Z)
    objects = [f"  - {{id: block, object_class: object, model: {block}, pose: {{xyz: [0, 0, {TCP_Z}], rpy_deg: [0, 0, 0]}}}}"]
    if pedestal:
        top = TCP_Z - block_height / 2
        stand = _block(tmp_path, "pedestal", 0.03, top / 2, fixed=True, depth=0.03, height=top)
        objects.append(
            f"  - {{id: pedestal, object_class: table, model: {stand}, pose: {{xyz: [0, 0, {top / 2}], rpy_deg: [0, 0, 0]}}, fixed: true}}"
        )
    hand = (
        "  hand_joints: [acme_finger_left_joint]\n  hand_open: [0.0]\n  hand_closed: [0.045]\n  hand_squeeze: [20.0]\n"
        if mimic
        else "  hand_joints: [acme_finger_left_joint, acme_finger_right_joint]\n  hand_open: [0.0, 0.0]\n  hand_closed: [0.045, 0.045]\n"
        "  hand_squeeze: [20.0, 20.0]\n"
    )
    text = (
        textwrap.dedent(f"""\
        robot:
          model: package://acme_gripper/urdf/{"acme_gripper_mimic" if mimic else "acme_gripper"}.urdf
          packages: {{acme_gripper: {GRIPPER}}}
          base_frame: acme_base
          mount_frame: world
          mount_pose: {{xyz: [0.0, 0.0, {BASE_Z}], rpy_deg: [0, 0, 0]}}
          arm_joints: [acme_lift]
          end_effector_frame: acme_tcp_link
          start_configuration: [0.0]
        """)
        + hand
        + extra
        + "virtual_walls: false\nplant_config: {time_step: 0.002}\nobjects:\n"
        + "\n".join(objects)
        + "\n"
    )
    path = tmp_path / "gripper.yaml"
    path.write_text(text)
    return load_scenario(str(path))


class LiftController(LeafSystem):
    """The lift joint's PD with gravity compensation of the gripper, its target rising by
    ``LIFT_M`` from ``t_lift`` on over one second."""

    def __init__(self, control, t_lift: float):
        super().__init__()
        handles = control
        plant = control.plant
        self._nq = plant.num_positions()
        self._q, self._v = handles.arm_position_indices[0], handles.arm_velocity_indices[0]
        self._weight = plant.CalcTotalMass(plant.CreateDefaultContext(), [handles.robot]) * 9.81
        self._t_lift = t_lift
        self.DeclareVectorInputPort("robot_state", plant.num_positions() + plant.num_velocities())
        self.DeclareVectorOutputPort("arm_torques", 1, self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        x = self.get_input_port().Eval(context)
        target = LIFT_M * float(np.clip(context.get_time() - self._t_lift, 0.0, 1.0))
        output.SetFromVector([self._weight + 3000.0 * (target - x[self._q]) - 150.0 * x[self._nq + self._v]])


def lift_with_the_hand(scenario, *, close: bool, t_close: float = 0.1, t_lift: float = 0.8, t_end: float = 2.6):
    """Closes the hand (or keeps it open) on the block and lifts; returns (handles, the grasp
    criterion's closure, mean normal force while lifted, the block's weight, how high it rose,
    the hand controller)."""
    builder = DiagramBuilder()
    handles, _ = add_scene(builder, scenario)
    plant = handles.plant
    control = make_control_plant(scenario)
    hand = builder.AddSystem(HandController(control))
    lift = builder.AddSystem(LiftController(control, t_lift))
    actuation = builder.AddSystem(RobotActuation(handles))
    command = builder.AddSystem(
        TrajectorySource(PiecewisePolynomial.ZeroOrderHold([0.0, t_close, 100.0], np.array([[0.0, float(close), float(close)]])))
    )
    state = plant.get_state_output_port(handles.robot)
    builder.Connect(state, hand.GetInputPort("robot_state"))
    builder.Connect(state, lift.get_input_port())
    builder.Connect(command.get_output_port(), hand.GetInputPort("hand_command"))
    builder.Connect(lift.get_output_port(), actuation.GetInputPort("arm_torques"))
    builder.Connect(hand.GetOutputPort("finger_torques"), actuation.GetInputPort("finger_torques"))
    builder.Connect(actuation.GetOutputPort("actuation"), plant.get_actuation_input_port(handles.robot))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant_context = plant.GetMyContextFromRoot(root)
    block = plant.GetBodyByName("block")
    z0 = block.EvalPoseInWorld(plant_context).translation()[2]
    forces = []
    t = t_lift + 1.0
    simulator.AdvanceTo(t)
    while t < t_end - 1e-9:  # held up: the criterion's normal force
        t += 0.1
        simulator.AdvanceTo(t)
        forces.append(hand_normal_force(handles, plant.get_contact_results_output_port().Eval(plant_context), "block"))
    rise = block.EvalPoseInWorld(plant_context).translation()[2] - z0
    weight = 0.1 * 9.81
    return handles, grasp_closure(handles, plant_context), float(np.mean(forces)), weight, float(rise), hand


def test_prismatic_fingers_close_on_a_block_with_forces_in_newtons_and_lift_it(tmp_path):
    scenario = gripper_scenario(tmp_path)
    handles, closure, force, weight, rise, hand = lift_with_the_hand(scenario, close=True)
    # Actuators from <limit effort="20">: newtons on the prismatic fingers.
    assert [handles.plant.get_joint_actuator(i).effort_limit() for i in handles.plant.GetJointActuatorIndices(handles.robot)] == [100.0, 20.0, 20.0]
    # Each finger stopped on the 0.06 m block: (0.10 - 0.06) / 2 of its 0.045 m travel.
    np.testing.assert_allclose(closure, (OPEN_GAP_M - 0.06) / 2 / TRAVEL_M, atol=0.02)
    assert all(0.0 < c < 1.0 for c in closure)
    assert force > 10 * weight  # squeezed (20 N a finger), not resting
    assert rise > 0.05 and lift_succeeded(rise, 0.05, closure, force, weight)
    # The PD in N/m: 1.875 x 20 N over the 0.045 m travel, within the 50 g finger's discrete bound.
    gains = hand.law.finger_gains
    np.testing.assert_allclose(gains.stiffness, min(1.875 * 20.0 / TRAVEL_M, 0.05 * (0.5 / 0.004) ** 2))
    np.testing.assert_allclose(gains.at_target, 0.016 * TRAVEL_M)


def test_a_block_wedged_in_the_open_hand_is_carried_but_the_lift_is_no_success(tmp_path):
    # 2 mm wider than the open gap, no pedestal: it sits wedged between the open pads.
    scenario = gripper_scenario(tmp_path, block_width=OPEN_GAP_M + 0.002, pedestal=False)
    handles, closure, force, weight, rise, _ = lift_with_the_hand(scenario, close=False)
    assert rise > 0.05  # carried up by the wedge ...
    assert force > weight  # ... pressed by the open pads ...
    assert all(c < MIN_GRASP_CLOSURE for c in closure)  # ... while no finger moved toward closed
    assert not grasp_is_real(closure, force, weight) and not lift_succeeded(rise, 0.05, closure, force, weight)


def test_a_mimic_finger_follows_the_commanded_one_and_is_no_command_of_its_own(tmp_path):
    scenario = gripper_scenario(tmp_path, mimic=True)
    handles, closure, force, weight, rise, hand = lift_with_the_hand(scenario, close=True)
    plant = handles.plant
    assert [m.joint.name() for m in handles.hand_mimics] == ["acme_finger_right_joint"] and handles.hand_mimics[0].leader == 0
    # One finger command, one finger actuator: the mimic is moved by the coupler constraint.
    assert hand.GetOutputPort("finger_torques").size() == 1
    assert sorted(plant.get_joint_actuator(i).joint().name() for i in plant.GetJointActuatorIndices(handles.robot)) == [
        "acme_finger_left_joint",
        "acme_lift",
    ]
    # The closure reports the mimic too: both fingers closed on the block, symmetrically.
    assert len(closure) == 2 and abs(closure[0] - closure[1]) < 0.02
    np.testing.assert_allclose(closure, (OPEN_GAP_M - 0.06) / 2 / TRAVEL_M, atol=0.03)
    assert plant.GetBodyByName("acme_finger_right").index() in handles.hand_bodies
    assert force > 5 * weight and lift_succeeded(rise, 0.05, closure, force, weight)


def test_a_mimic_follower_listed_alone_commands_its_leader(tmp_path):
    scenario = gripper_scenario(tmp_path, mimic=True)
    text = Path(scenario.source).read_text().replace("hand_joints: [acme_finger_left_joint]", "hand_joints: [acme_finger_right_joint]")
    Path(scenario.source).write_text(text)
    loaded = load_scenario(scenario.source)
    assert loaded.robot.hand_joints == ["acme_finger_left_joint"]
    control = make_control_plant(loaded)
    assert [joint.name() for joint in control.hand_joints] == ["acme_finger_left_joint"] and control.hand_mimics


def test_the_open_hand_aperture_is_measured_from_the_finger_geometry(tmp_path, planning_models):
    assert hand_aperture(PlanningModel(gripper_scenario(tmp_path))) == pytest.approx(OPEN_GAP_M, abs=1e-9)
    assert hand_aperture(PlanningModel(gripper_scenario(tmp_path, mimic=True))) == pytest.approx(OPEN_GAP_M, abs=1e-9)
    # The three-fingered hands: wider than the 0.08 m mug, as the DESIGN's "about 0.12 m" hand.
    assert 0.09 < hand_aperture(planning_models("mug_table")) < 0.13
    assert 0.09 < hand_aperture(planning_models("mug_table_jaco2")) < 0.13


def _mug_table_with(tmp_path, *, radius: float, robot_extra: str = ""):
    """mug_table with its mug replaced by one of ``radius`` (same height and handle)."""
    mug = (MODELS_DIR / "objects" / "mug.sdf").read_text().replace("<radius>0.04</radius>", f"<radius>{radius}</radius>")
    (tmp_path / "wide_mug.sdf").write_text(mug)
    text = (DIAGRAMS_DIR / "mug_table.yaml").read_text().replace("package://sct_drake_models/objects/mug.sdf", str(tmp_path / "wide_mug.sdf"))
    text = text.replace("  start_configuration:", robot_extra + "  start_configuration:")
    (tmp_path / "wide_mug.yaml").write_text(text)
    return load_scenario(str(tmp_path / "wide_mug.yaml"))


def test_a_mug_wider_than_the_open_hand_is_refused_before_activation_and_the_normal_mug_is_not(tmp_path, planning_models):
    from sct_drake.station.explanation import describe_reason

    result = PlanningSubsystem(_mug_table_with(tmp_path, radius=0.07)).plan_from_start()
    assert not result.feasible and result.feasibility.failed_step == "A1" and result.reason.kind == "hand_aperture"
    assert "140.00 mm wide" in result.reason.detail and "the open hand takes 104.26 mm" in result.reason.detail
    assert result.reason.bodies == ["mug::mug"]
    assert "does not fit in the open hand" in describe_reason(result.reason.to_dict(), "A1")
    # The shipped 0.08 m mug fits (its handle is not across the closing direction).
    model = planning_models("mug_table")
    task = model.tasks()["mug"]
    poses = task.tsr.poses(task.tsr.closest(model.handles.end_effector_frame.CalcPoseInWorld(model.plant_context)))
    assert grasp_via_index(task) == task.template.via_index("grasp") and aperture_reason(model, task, poses) is None


def test_a_declared_hand_aperture_overrides_the_measured_one_and_a_bad_one_is_a_one_line_error(tmp_path):
    model = PlanningModel(_mug_table_with(tmp_path, radius=0.07, robot_extra="  hand_aperture_m: 0.16\n"))
    assert hand_aperture(model) == 0.16
    task = model.tasks()["mug"]
    assert (
        aperture_reason(model, task, task.tsr.poses(task.tsr.closest(model.handles.end_effector_frame.CalcPoseInWorld(model.plant_context)))) is None
    )
    with pytest.raises(ScenarioError) as error:
        _mug_table_with(tmp_path, radius=0.04, robot_extra="  hand_aperture_m: -0.1\n")
    assert "robot.hand_aperture_m" in str(error.value) and "\n" not in str(error.value)


def _scaled_vendor_arm(tmp_path, *, effort: float, mass_scale: float, lengths):
    """test_vendor_robot's n-joint arm with every effort limit ``effort`` and every link's mass
    and inertia scaled by ``mass_scale``."""
    from test_vendor_robot import scenario_file, vendor_arm

    package = vendor_arm(tmp_path, lengths)
    urdf = package / "urdf" / "acme.urdf"
    text = urdf.read_text().replace('effort="30"', f'effort="{effort}"').replace('<mass value="1.0"/>', f'<mass value="{mass_scale}"/>')
    for value in ("0.01", "0.002"):
        text = text.replace(f'"{value}"', f'"{float(value) * mass_scale:g}"')
    urdf.write_text(text)
    joints = [f"acme_joint_{i}" for i in range(len(lengths))]
    return make_control_plant(load_scenario(scenario_file(tmp_path, package, joints, [0.1] * len(lengths))))


@pytest.mark.parametrize("effort, mass_scale", [(30.0, 1.0), (60.0, 1.0), (30.0, 4.0), (120.0, 0.25)])
def test_default_impedance_gains_scale_with_the_robots_efforts_lengths_and_inertia(tmp_path, effort, mass_scale):
    lengths = [0.3, 0.4, 0.35]
    control = _scaled_vendor_arm(tmp_path, effort=effort, mass_scale=mass_scale, lengths=lengths)
    gains = impedance_gains_for(control, ImpedanceGains())
    # The spring at the reference error asks the weakest lever (the whole stretched arm) for its effort limit.
    assert gains.translational_stiffness == pytest.approx(effort / (sum(lengths) + 0.1) / REFERENCE_ERROR_M)
    assert gains.rotational_stiffness == pytest.approx(effort) and gains.null_space_stiffness == pytest.approx(effort / 5.0)
    # The posture damping grows with the square root of stiffness x inertia.
    reference = impedance_gains_for(_scaled_vendor_arm(tmp_path / "ref", effort=30.0, mass_scale=1.0, lengths=lengths), ImpedanceGains())
    assert gains.null_space_damping == pytest.approx(reference.null_space_damping * np.sqrt(effort / 30.0 * mass_scale), rel=1e-6)
    assert gains.joint_damping == pytest.approx(gains.null_space_damping / 2)
    # A number in the scenario's control block wins over the derived one.
    assert impedance_gains_for(control, ImpedanceGains(translational_stiffness=123.0)).translational_stiffness == 123.0


def test_default_finger_gains_follow_the_squeeze_the_travel_and_the_joint_type(tmp_path):
    edan = finger_gains_for(make_control_plant(load_scenario("mug_table")), HandGains())
    np.testing.assert_allclose(edan.stiffness, 6.0)  # 1.875 x 4 Nm over 1.25 rad, in Nm/rad
    jaco2 = finger_gains_for(make_control_plant(load_scenario("mug_table_jaco2")), HandGains())
    np.testing.assert_allclose(jaco2.stiffness, 1.875 * 2.0 / 1.2)  # a weaker hand, weaker gains
    assert np.all(jaco2.damping < edan.damping)
    light = make_control_plant(gripper_scenario(tmp_path))
    gripper = finger_gains_for(light, HandGains())  # N/m, bounded by the 50 g finger's digital PD
    np.testing.assert_allclose(gripper.stiffness, 0.05 * (0.5 / HandGains().control_period) ** 2)
    # A mimic adds its inertia to the joint it follows: the bound doubles, the squeeze rule decides.
    mimic = finger_gains_for(
        make_control_plant(gripper_scenario(tmp_path / "m", mimic=True) if (tmp_path / "m").mkdir() is None else None), HandGains()
    )
    np.testing.assert_allclose(mimic.stiffness, 1.875 * 20.0 / TRAVEL_M)
    assert finger_gains_for(light, HandGains(finger_stiffness=50.0, settled_speed=0.01)).stiffness.tolist() == [50.0, 50.0]


def test_a_transmission_on_a_mimic_finger_is_dropped_so_it_is_never_driven_on_its_own(tmp_path):
    package = tmp_path / "acme_gripper"
    (package / "urdf").mkdir(parents=True)
    (package / "package.xml").write_text((GRIPPER / "package.xml").read_text())
    urdf = (
        (GRIPPER / "urdf" / "acme_gripper_mimic.urdf")
        .read_text()
        .replace(
            "</robot>",
            """  <transmission name="right_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="acme_finger_right_joint"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="acme_finger_right_actuator"/>
  </transmission>
</robot>""",
        )
    )
    (package / "urdf" / "acme_gripper_mimic.urdf").write_text(urdf)
    scenario = gripper_scenario(tmp_path, mimic=True)
    text = Path(scenario.source).read_text().replace(f"acme_gripper: {GRIPPER}", f"acme_gripper: {package}")
    Path(scenario.source).write_text(text)
    control = make_control_plant(load_scenario(scenario.source))
    plant = control.plant
    assert sorted(plant.get_joint_actuator(i).joint().name() for i in plant.GetJointActuatorIndices(control.robot)) == [
        "acme_finger_left_joint",
        "acme_lift",
    ]
    assert RobotActuation(control).GetOutputPort("actuation").size() == 2


def test_a_hand_joint_is_held_still_exactly_when_its_open_and_closed_positions_agree():
    from sct_drake.control.gains import HELD_SPAN, held_still

    opened = [0.0, 0.3, -0.2, 1.0]
    closed = [0.0, 0.3 + HELD_SPAN / 2, -0.2 + 1e-6, 0.0]
    assert held_still(opened, closed).tolist() == [True, True, False, False]
