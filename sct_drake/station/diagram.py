"""Diagram builders.

``make_posture_hold_diagram`` is the simulation of a scenario with the robot held at its start
posture (the foundation's demo and model tests); the shared-control diagram is built on the
same scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role, SceneGraph
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from sct_drake.control.diff_ik import DiffIkLaw
from sct_drake.control.gains import impedance_gains_for
from sct_drake.control.gravity import GravityForces
from sct_drake.planning import PlanningSubsystem
from sct_drake.planning.ik import resolve_start_pose
from sct_drake.planning.walls import WallGuard
from sct_drake.scene.drivers import IiwaLcm, is_lcm, is_velocity
from sct_drake.scene.joysticks import (
    NUM_BUTTONS,
    AutomatonJoystick,
    BrowserJoystick,
    ExternalJoystick,
    RecordedJoystick,
    SimulatedUserJoystick,
    joystick_task,
)
from sct_drake.scene.mismatch import is_none, world_scenario
from sct_drake.scene.paths import ScenarioError, package_dirs, resolve_model_path
from sct_drake.scene.plant import SceneHandles, add_scene, make_control_plant, populate_plant
from sct_drake.scene.scenario import Scenario
from sct_drake.station.jaco_sim_driver import add_jaco_sim_driver
from sct_drake.station.lcm_driver import MeasuredSceneState, add_controller_side, add_lcm_interface, add_sim_driver
from sct_drake.station.lcm_estop import EstopFromAbort, add_estop
from sct_drake.station.lcm_iiwa import add_iiwa_controller_side, add_iiwa_sim_driver
from sct_drake.station.lcm_jaco import add_jaco_controller_side
from sct_drake.station.mismatch import WorldMismatch, add_world_mismatch
from sct_drake.systems.actuation import RobotActuation
from sct_drake.systems.automaton import Automaton
from sct_drake.systems.diff_ik import DiffIkController, FingerPositions
from sct_drake.systems.guidance import NullspacePosture
from sct_drake.systems.hand import HandController
from sct_drake.systems.impedance import CartesianImpedanceController
from sct_drake.systems.interpolator import SlerpInterpolator
from sct_drake.systems.joystick import Joystick
from sct_drake.systems.joystick_sources import JoystickMixer, MeshcatGamepadJoystickSource, MeshcatKeyboardJoystickSource, ScriptedJoystickSource
from sct_drake.systems.obstacle_driver import ObstacleDriver
from sct_drake.systems.posture import JointPostureController
from sct_drake.systems.recording import JoystickRecorder, load_recording
from sct_drake.systems.shared_control import SharedControlStateMachine
from sct_drake.systems.users import UserModel, add_user


@dataclass
class BuiltDiagram:
    diagram: Diagram
    handles: SceneHandles
    scene_graph: SceneGraph
    visualizer: MeshcatVisualizer | None = None


def add_visualization(builder: DiagramBuilder, scene_graph: SceneGraph, meshcat: Meshcat) -> MeshcatVisualizer:
    """Illustration geometry (the virtual walls drawn translucent) and, hidden, the collision shapes."""
    visualizer = MeshcatVisualizer.AddToBuilder(
        builder, scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration, prefix="illustration")
    )
    MeshcatVisualizer.AddToBuilder(
        builder, scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kProximity, prefix="collision", visible_by_default=False)
    )
    return visualizer


def add_obstacle_driver(builder: DiagramBuilder, handles: SceneHandles) -> ObstacleDriver | None:
    """The scenario's moving obstacles (``sct_drake.scene.obstacles``) driven along their waypoints
    through the plant's applied spatial forces; None for a scenario without obstacles."""
    if not handles.obstacles:
        return None
    plant = handles.plant
    driver = builder.AddNamedSystem("obstacle_driver", ObstacleDriver(handles))
    builder.Connect(plant.get_body_poses_output_port(), driver.GetInputPort("body_poses"))
    builder.Connect(plant.get_body_spatial_velocities_output_port(), driver.GetInputPort("body_spatial_velocities"))
    builder.Connect(driver.GetOutputPort("spatial_forces"), plant.get_applied_spatial_force_input_port())
    return driver


def add_start_posture_hold(builder: DiagramBuilder, handles: SceneHandles, control: SceneHandles) -> JointPostureController:
    """A :class:`JointPostureController` in ``builder`` holding the robot of ``handles`` at its
    start positions; its ``actuation`` is the caller's to connect."""
    plant = handles.plant
    controller = builder.AddNamedSystem("posture_controller", JointPostureController(control))
    desired = builder.AddNamedSystem("desired_posture", ConstantVectorSource(plant.GetPositionsFromArray(handles.robot, plant.GetDefaultPositions())))
    builder.Connect(plant.get_state_output_port(handles.robot), controller.GetInputPort("robot_state"))
    builder.Connect(desired.get_output_port(), controller.GetInputPort("desired_positions"))
    return controller


def make_posture_hold_diagram(scenario: Scenario, meshcat: Meshcat | None = None) -> BuiltDiagram:
    scenario = resolve_start_pose(scenario)
    builder = DiagramBuilder()
    handles, scene_graph = add_scene(builder, scenario)
    plant = handles.plant
    controller = add_start_posture_hold(builder, handles, make_control_plant(scenario))
    builder.Connect(controller.GetOutputPort("actuation"), plant.get_actuation_input_port(handles.robot))
    add_obstacle_driver(builder, handles)
    visualizer = add_visualization(builder, scene_graph, meshcat) if meshcat is not None else None
    diagram = builder.Build()
    diagram.set_name(f"posture_hold[{scenario.source}]")
    return BuiltDiagram(diagram=diagram, handles=handles, scene_graph=scene_graph, visualizer=visualizer)


@dataclass
class SharedControlDiagram:
    """What :func:`MakeSharedControlDiagram` built, with handles to its parts."""

    diagram: Diagram
    handles: SceneHandles
    scene_graph: SceneGraph
    planner: PlanningSubsystem
    state_machine: SharedControlStateMachine
    interpolator: SlerpInterpolator
    joystick: Joystick
    source: object | None
    task: str  # the task the joystick source drives or is judged on
    joystick_end_s: float | None  # a recording's last sample (s); None for other sources
    visualizer: MeshcatVisualizer | None = None
    lcm: object | None = None  # the DrakeLcm bus of an LCM driver
    world: WorldMismatch | None = None  # the simulated world's mismatch (scenario.mismatch), if any

    def initialize(self, root_context, q_robot=None) -> None:
        """Starts the interpolator and the commanded pose at the measured EE pose: the simulated
        plant's, or, against a driver with no plant in the diagram, the pose at the robot's
        positions ``q_robot`` (its first status; default the scenario's start)."""
        if self.scene_graph is not None:
            plant_context = self.handles.plant.GetMyContextFromRoot(root_context)
        else:
            plant_context = self.handles.plant.CreateDefaultContext()
            if q_robot is not None:
                self.handles.plant.SetPositions(plant_context, self.handles.robot, np.asarray(q_robot, dtype=float))
            supervisor = self.diagram.GetSubsystemByName("supervisor")
            supervisor.set_start(
                supervisor.GetMyMutableContextFromRoot(root_context), self.handles.plant.GetPositions(plant_context, self.handles.robot)
            )
        if self.world is not None:  # the world's drawn inertias and damping, in its context only
            self.world.apply(self.handles.plant, plant_context)
        X = self.handles.end_effector_frame.CalcPoseInWorld(plant_context)
        self.interpolator.set_pose(self.interpolator.GetMyMutableContextFromRoot(root_context), X)
        self.state_machine.set_command(self.state_machine.GetMyMutableContextFromRoot(root_context), X)

    def hand_state(self, root_context) -> float:
        """The hand controller's state (``HAND_OPEN``, closing, closed ...) in ``root_context``."""
        hand = self.diagram.GetSubsystemByName("hand_controller")
        return float(hand.GetOutputPort("hand_state").Eval(hand.GetMyContextFromRoot(root_context))[0])

    def plans(self, root_context) -> tuple:
        """Every plan result of the state machine in this run (from ``root_context``)."""
        return self.state_machine.plans(self.state_machine.GetMyContextFromRoot(root_context))


def MakeSharedControlDiagram(
    scenario: Scenario,
    meshcat: Meshcat | None = None,
    *,
    planner=None,
    activation: str = "checked",
    record=None,
    page=None,
    sim_driver: bool = True,
    lcm=None,
    command_clock: str = "diagram",
) -> SharedControlDiagram:
    """The shared-control system of the paper as one Drake diagram.

    joystick source -> Joystick -> SharedControlStateMachine (planning subsystem on its own
    plant) -> SlerpInterpolator -> CartesianImpedanceController (+ HandController) -> plant.

    The scenario says everything else: the joystick source (``scenario.joystick``,
    ``sct_drake.scene.joysticks``), the state machine's refinement policy, re-checks and fallback
    guidance (``scenario.control.state_machine``), the plant (``scenario.plant_config``).
    ``planner``: the planning subsystem to use (default: one built for the scenario).
    ``activation``: ``checked`` (the paper's framework: only feasible tasks are activated),
    ``always`` (the evaluation's ground truth: every task is activated with its template SCT,
    A1-A2 only predict) or ``off`` (no shared control: default mode only; a simulated user's hand
    button drives the hand). ``record``: a path where a
    :class:`~sct_drake.systems.recording.JoystickRecorder` writes what the source sends
    (``t,axis0,axis1,axis2,mode,abort``), replayable as a ``!RecordedJoystick``. ``page``: where a
    ``!BrowserJoystick`` reads its keys and gamepad (a :class:`~sct_drake.station.live.LiveGate`;
    default ``meshcat`` itself). The ``background`` refinement policy builds a second planner, with
    a model of its own, for the worker (and one more for the re-checks). With guidance on, the
    impedance controller's null space holds the suggestion's configuration from the ``guide``
    press on (``NullspacePosture``), which a source with a ``guide`` output drives (the Automaton,
    the keyboard, the gamepad; exported as ``joystick_guide`` with ``!ExternalJoystick``).

    With an LCM driver (``scenario.driver``, ``sct_drake.scene.drivers``) the controller reads the
    robot's state from the driver's status and sends the supervisor's command
    (``sct_drake.station.lcm_driver``); the scene it plans in is the scenario's, the objects where
    it puts them. ``sim_driver``: the simulated driver (the plant behind the same messages) is in the
    same diagram, on the driver's bus (``memq://`` for one process); without it the diagram drives
    whatever answers on the bus (``sct-drake run``). ``lcm``: the bus to use (a ``DrakeLcm``;
    default a new one on the driver's ``lcm_url``). ``command_clock``: how commands are stamped,
    ``diagram`` (its time; a rerun is identical) or ``wall`` (the wall clock since the epoch, as
    a real arm's driver reads them: ``sct-drake run``; ``sct_drake.station.lcm_stamp``).
    """
    scenario = resolve_start_pose(scenario)
    builder = DiagramBuilder()
    driver = scenario.driver
    over_lcm, velocity = is_lcm(driver), is_velocity(driver)
    mismatched = not is_none(scenario.mismatch)
    if mismatched and over_lcm:
        raise ScenarioError(f"{scenario.source}: field 'mismatch': a mismatched world is simulated with driver !Simulated only")
    # The simulated world: its objects where the mismatch puts them (the planner's stay where the scenario says).
    handles, scene_graph = add_scene(builder, world_scenario(scenario)) if not over_lcm or sim_driver else (None, None)
    control = make_control_plant(scenario)
    planner = planner or PlanningSubsystem(scenario)
    start_context = control.plant.CreateDefaultContext()
    X_start = control.end_effector_frame.CalcPoseInWorld(start_context)
    if over_lcm:  # the controller knows the world from the status and the scenario, not from the plant
        impedance_gains = impedance_gains_for(control, scenario.control.impedance)
        model = populate_plant(MultibodyPlant(time_step=0.0), scenario)
        lcm = add_lcm_interface(builder, driver.lcm_url, lcm)
        if velocity:  # a joint-velocity arm: differential IK, the fingers' positions beside
            robot_state, supervisor, finger_input = add_jaco_controller_side(builder, driver, lcm, model, control, command_clock=command_clock)
        else:  # a torque arm: Panda's messages, or the iiwa's
            add_side = add_iiwa_controller_side if isinstance(driver, IiwaLcm) else add_controller_side
            robot_state, supervisor = add_side(
                builder,
                driver,
                lcm,
                model,
                control,
                period=impedance_gains.period,
                joint_damping=impedance_gains.joint_damping,
                command_clock=command_clock,
            )
        measured = builder.AddNamedSystem("measured_scene", MeasuredSceneState(model))
        builder.Connect(robot_state, measured.get_input_port())
        plant_state = measured.GetOutputPort("plant_state")
        actuation_input = supervisor.GetInputPort("velocity" if velocity else "actuation")
        estop = add_estop(builder, driver.estop_channel, lcm)
        stop = builder.AddNamedSystem("estop_from_abort", EstopFromAbort())  # the channel's, or the abort button held
        builder.Connect(estop.GetOutputPort("estop"), stop.GetInputPort("channel_estop"))
        builder.Connect(stop.GetOutputPort("estop"), supervisor.GetInputPort("estop"))
        builder.Connect(estop.GetOutputPort("reset"), supervisor.GetInputPort("estop_reset"))
        if handles is not None and velocity:
            add_jaco_sim_driver(builder, driver, lcm, handles)
        elif handles is not None:
            add_driver = add_iiwa_sim_driver if isinstance(driver, IiwaLcm) else add_sim_driver
            add_driver(builder, driver, lcm, handles, joint_damping=impedance_gains.joint_damping)
        handles = handles or model
    else:
        model, supervisor = handles, None
        plant_state = handles.plant.get_state_output_port()
        robot_state = handles.plant.get_state_output_port(handles.robot)
        actuation_input = handles.plant.get_actuation_input_port(handles.robot)
    plant = handles.plant

    joystick = builder.AddNamedSystem(
        "joystick", Joystick(max_linear_speed=scenario.control.speeds.max_linear_speed, max_angular_speed=scenario.control.speeds.max_angular_speed)
    )
    machine_settings = scenario.control.state_machine
    guidance = machine_settings.guidance
    choice = scenario.joystick
    task = joystick_task(choice) or planner.default_task()
    if task not in planner.tasks():
        raise ScenarioError(f"{scenario.source}: field 'joystick.task': no task '{task}' in the scenario (tasks: {', '.join(planner.tasks())})")
    script = recorded_samples(choice, scenario) if isinstance(choice, RecordedJoystick) else None
    background = machine_settings.refinement == "background"
    worker = PlanningSubsystem(scenario, settings=planner.settings) if background else None
    rechecks_in_worker = background and machine_settings.recheck and activation == "checked"
    recheck_worker = PlanningSubsystem(scenario, settings=planner.settings) if rechecks_in_worker else None
    # The virtual walls outside a task, on a scratch context of the planner's model (never its context).
    walls = WallGuard(planner.model) if scenario.virtual_walls and getattr(planner, "model", None) is not None else None
    fsm = builder.AddNamedSystem(
        "shared_control",
        SharedControlStateMachine(
            planner,
            model,
            initial_pose=X_start,
            activation=activation,
            settings=machine_settings,
            worker_planner=worker,
            recheck_planner=recheck_worker,
            guidance=guidance,
            walls=walls,
        ),
    )
    speeds = scenario.control.speeds
    interpolator = builder.AddNamedSystem(
        "interpolator", SlerpInterpolator(initial_pose=X_start, max_linear_speed=speeds.max_linear_speed, max_angular_speed=speeds.max_angular_speed)
    )
    gravity = GravityForces(control.plant)  # computed once per 4 ms for the arm's law and the fingers' PD
    if velocity:  # the interpolated pose tracked by differential IK; the fingers commanded their positions
        arm = builder.AddNamedSystem("diff_ik_controller", DiffIkController(control, DiffIkLaw.for_driver(control, driver)))
    else:
        arm = builder.AddNamedSystem("impedance_controller", CartesianImpedanceController(control, gravity=gravity))
    hand = builder.AddNamedSystem("hand_controller", HandController(control, gravity=gravity))  # with a velocity arm: its settle test only
    actuation = None if velocity else builder.AddNamedSystem("robot_actuation", RobotActuation(model))
    if guidance or walls is not None:  # the suggestion's configuration when guided, the arm's while the walls hold it
        posture = builder.AddNamedSystem("nullspace_posture", NullspacePosture(scenario.robot.start_configuration, period=fsm.period))
        builder.Connect(fsm.GetOutputPort("status"), posture.GetInputPort("status"))
    else:
        posture = builder.AddNamedSystem("nullspace_posture", ConstantVectorSource(np.array(scenario.robot.start_configuration)))

    source_system = None
    if isinstance(choice, AutomatonJoystick):
        source_system = builder.AddNamedSystem("automaton", Automaton(planner, model, task))
        builder.Connect(fsm.GetOutputPort("status"), source_system.GetInputPort("status"))
        builder.Connect(plant_state, source_system.GetInputPort("plant_state"))
    elif isinstance(choice, SimulatedUserJoystick):
        try:
            user = UserModel.of(choice.impairment, choice.seed)
        except ValueError as error:
            raise ScenarioError(f"{scenario.source}: field 'joystick.impairment': {error}") from None
        source_system = add_user(
            builder,
            user,
            planner,
            model,
            task,
            state_machine=fsm,
            joystick=joystick,
            hand=hand,
            shared_control=activation != "off",
            plant_state=plant_state,
        )
    elif isinstance(choice, RecordedJoystick):
        source_system = builder.AddNamedSystem("scripted_joystick", ScriptedJoystickSource(*script))
    elif isinstance(choice, BrowserJoystick):
        source_system = add_browser_joystick(builder, choice, page if page is not None else meshcat)
    elif not isinstance(choice, ExternalJoystick):
        raise ScenarioError(f"{scenario.source}: field 'joystick': unknown joystick source {type(choice).__name__}")
    if source_system is not None:
        builder.Connect(source_system.GetOutputPort("axes"), joystick.GetInputPort("axes"))
        builder.Connect(source_system.GetOutputPort("buttons"), joystick.GetInputPort("buttons"))
        if source_system.HasOutputPort("guide"):
            builder.Connect(source_system.GetOutputPort("guide"), fsm.GetInputPort("guide"))
        if record is not None:
            recorder = builder.AddNamedSystem("joystick_recorder", JoystickRecorder(record))
            builder.Connect(source_system.GetOutputPort("axes"), recorder.GetInputPort("axes"))
            builder.Connect(source_system.GetOutputPort("buttons"), recorder.GetInputPort("buttons"))
    else:
        builder.ExportInput(joystick.GetInputPort("axes"), "joystick_axes")
        builder.ExportInput(joystick.GetInputPort("buttons"), "joystick_buttons")
        builder.ExportInput(fsm.GetInputPort("guide"), "joystick_guide")

    builder.Connect(joystick.GetOutputPort("axes"), fsm.GetInputPort("joystick_axes"))
    builder.Connect(joystick.GetOutputPort("twist"), fsm.GetInputPort("joystick_twist"))
    builder.Connect(joystick.GetOutputPort("abort"), fsm.GetInputPort("abort"))
    if over_lcm:
        builder.Connect(joystick.GetOutputPort("abort"), stop.GetInputPort("abort"))
    builder.Connect(plant_state, fsm.GetInputPort("plant_state"))
    builder.Connect(hand.GetOutputPort("hand_state"), fsm.GetInputPort("hand_state"))
    builder.Connect(fsm.GetOutputPort("commanded_pose"), interpolator.GetInputPort("commanded_pose"))
    if not (isinstance(choice, SimulatedUserJoystick) and activation == "off"):  # without shared control the user closes the hand
        builder.Connect(fsm.GetOutputPort("hand_command"), hand.GetInputPort("hand_command"))
    world = None
    measured = robot_state
    if mismatched:  # the world's actuators and encoders (sct_drake.station.mismatch; torque arms only)
        world = add_world_mismatch(
            builder, scenario, handles, scene_graph, period=arm.gains.period, arm_torques=arm.GetOutputPort("arm_torques"), robot_state=robot_state
        )
        measured = world.robot_state
    builder.Connect(measured, hand.GetInputPort("robot_state"))
    if velocity:
        fingers = builder.AddNamedSystem("finger_positions", FingerPositions(control, period=driver.status_period_s))
        builder.Connect(fsm.GetOutputPort("hand_command"), fingers.GetInputPort("hand_command"))
        builder.Connect(fingers.GetOutputPort("finger_positions"), finger_input)
        builder.Connect(arm.GetOutputPort("arm_velocities"), actuation_input)
    else:
        builder.Connect(world.arm_torques if mismatched else arm.GetOutputPort("arm_torques"), actuation.GetInputPort("arm_torques"))
        builder.Connect(hand.GetOutputPort("finger_torques"), actuation.GetInputPort("finger_torques"))
        builder.Connect(actuation.GetOutputPort("actuation"), actuation_input)
    builder.Connect(measured, arm.GetInputPort("robot_state"))
    builder.Connect(interpolator.GetOutputPort("pose"), arm.GetInputPort("desired_pose"))
    builder.Connect(posture.get_output_port(), arm.GetInputPort("nullspace_posture"))
    for name in ("reason", "status", "mode", "commanded_pose"):
        builder.ExportOutput(fsm.GetOutputPort(name), name)
    if supervisor is not None:
        builder.ExportOutput(supervisor.GetOutputPort("summary"), "supervisor")
    if scene_graph is not None:  # the simulated world
        add_obstacle_driver(builder, handles)
        builder.ExportOutput(plant.get_state_output_port(), "plant_state")
        builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    else:
        builder.ExportOutput(plant_state, "plant_state")
    visualizer = add_visualization(builder, scene_graph, meshcat) if meshcat is not None and scene_graph is not None else None
    diagram = builder.Build()
    diagram.set_name("shared_control")
    end_s = float(script[0][-1]) if script is not None and len(script[0]) else None
    return SharedControlDiagram(
        diagram, handles, scene_graph, planner, fsm, interpolator, joystick, source_system, task, end_s, visualizer, lcm if over_lcm else None, world
    )


def recorded_samples(choice: RecordedJoystick, scenario: Scenario) -> tuple:
    """``(times, axes, buttons)`` of a ``!RecordedJoystick``: its file read, or its inline samples."""
    if choice.file:
        return load_recording(resolve_model_path(choice.file, source=scenario.source, field_name="joystick.file", packages=package_dirs(scenario)))
    times = np.asarray(choice.times, dtype=float)
    axes = np.asarray(choice.axes, dtype=float).reshape(len(times), 3)
    buttons = np.asarray(choice.buttons, dtype=float).reshape(len(times), NUM_BUTTONS) if choice.buttons else np.zeros((len(times), NUM_BUTTONS))
    return times, axes, buttons


def add_browser_joystick(builder: DiagramBuilder, choice: BrowserJoystick, page):
    """The keyboard and/or gamepad of ``page`` (a Meshcat or a LiveGate), mixed when both; the
    system whose ``axes``, ``buttons`` and ``guide`` drive the joystick."""
    if page is None:
        raise ValueError("a !BrowserJoystick needs a Meshcat page (meshcat= or page=)")
    labels = dict(choice.key_labels) or None
    parts = []
    if choice.keyboard:
        parts.append(builder.AddNamedSystem("keyboard_joystick", MeshcatKeyboardJoystickSource(page, labels=labels)))
    if choice.gamepad:
        parts.append(builder.AddNamedSystem("gamepad_joystick", MeshcatGamepadJoystickSource(page)))
    if len(parts) == 1:
        return parts[0]
    mixer = builder.AddNamedSystem("joystick_mixer", JoystickMixer())
    for suffix, part in zip(("a", "b"), parts):
        for port in ("axes", "buttons", "guide"):
            builder.Connect(part.GetOutputPort(port), mixer.GetInputPort(f"{port}_{suffix}"))
    return mixer
