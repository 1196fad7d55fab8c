"""Scenarios: what a simulation or a planning model is built from, as data.

A scenario is a YAML file (see ``diagrams/*.yaml``) loaded with Drake's ``yaml_load_typed`` into
the :class:`Scenario` dataclass below (:func:`load_scenario`; :func:`load_scenario_from_string` for
inline YAML). Everything robot-specific is in the scenario; the package hard-codes no joint or link
name. A mistake raises :class:`ScenarioError` with a one-line message naming the file and the field.
"""

import copyreg
import dataclasses
import math
from dataclasses import dataclass, field

from pydrake.common.yaml import yaml_load_typed
from pydrake.multibody.plant import MultibodyPlantConfig

from sct_drake.errors import SctDrakeError, read_text_file
from sct_drake.geometry.poses import Pose
from sct_drake.scene.actuators import fold_mimic_followers
from sct_drake.scene.drivers import DriverConfig, Simulated, validate_driver
from sct_drake.scene.joysticks import AutomatonJoystick, JoystickSource, joystick_task, validate_joystick
from sct_drake.scene.mismatch import Mismatch, validate_mismatch
from sct_drake.scene.obstacles import ObstacleSpec, validate_obstacles
from sct_drake.scene.paths import (  # noqa: F401 (the scenario's path lookup, re-exported here)
    DEFAULT_SCENARIO,
    DIAGRAMS_DIR,
    MAX_ANGLE_DEG,
    MAX_POSITION_M,
    MODELS_DIR,
    MODELS_PACKAGE_NAME,
    PACKAGE_ROOT,
    REPOSITORY_ROOT,
    ScenarioError,
    available_scenarios,
    check_angles_deg,
    package_dirs,
    resolve_model_path,
    scenario_dir,
    scenario_path,
    split_package_uri,
)
from sct_drake.scene.schema import first_mismatch
from sct_drake.scene.settings import ControlSettings, validate_control_settings
from sct_drake.scene.yaml_limits import UNPARSED, check_yaml_file_size, check_yaml_limits, load_plain

#: Drake's MultibodyPlantConfig.contact_model values.
CONTACT_MODELS = ("point", "hydroelastic", "hydroelastic_with_fallback")
#: Drake's MultibodyPlantConfig.discrete_contact_approximation values ("": Drake's default, TAMSI).
CONTACT_APPROXIMATIONS = ("", "tamsi", "sap", "similar", "lagged")
#: Drake's MultibodyPlantConfig.contact_surface_representation values.
SURFACE_REPRESENTATIONS = ("triangle", "polygon")
#: Largest simulation time step accepted (s): beyond it contact and the 4 ms controllers fall apart.
MAX_TIME_STEP_S = 0.05
#: Top-level fields of earlier releases, now in ``plant_config``.
MOVED_FIELDS = {"time_step": "plant_config.time_step", "contact_model": "plant_config.contact_model"}


def default_plant_config() -> MultibodyPlantConfig:
    """The simulation plant unless the scenario says otherwise: a 2 ms discrete step, point contact,
    SAP's lagged approximation (Drake's defaults for the rest)."""
    return MultibodyPlantConfig(time_step=0.002, contact_model="point", discrete_contact_approximation="lagged")


def _plant_config_from(values: dict) -> MultibodyPlantConfig:
    return MultibodyPlantConfig(**values)


# Scenarios travel to sweep workers: MultibodyPlantConfig pickles by its fields.
copyreg.pickle(
    MultibodyPlantConfig, lambda config: (_plant_config_from, ({item.name: getattr(config, item.name) for item in MultibodyPlantConfig.__fields__},))
)


@dataclass
class RobotSpec:
    """The robot, named entirely by the scenario.

    Fields:
        model: URDF/SDF of the arm and hand (a ``package://sct_drake_models/...`` URI or a path).
        base_frame: the frame of the robot model that is welded to the mount.
        mount_frame: the frame it is welded to, ``model_instance_name::frame`` (for instance the
            wheelchair's arm mount), or ``world``.
        arm_joints: the arm's joints in order, base to flange (8 on the EDAN-like arm).
        end_effector_frame: the frame whose pose the shared control commands (the tool centre
            point of the hand).
        hand_joints: the commanded finger joints, revolute or prismatic, any count (may be
            empty: no hand). A joint that ``<mimic>``s one of them follows it (a coupler
            constraint; discrete SAP plants and continuous ones honour it); listed, it is folded into
            its leader when the scenario loads (``sct_drake.scene.actuators.fold_mimic_followers``).
        hand_open: finger joint positions of the open hand (rad, or m for a prismatic finger),
            one per hand joint.
        hand_closed: finger joint positions the closing command drives toward (rad or m); on an
            object the fingers stop earlier and squeeze.
        start_configuration: arm joint positions at the start (rad), one per arm joint, inside
            the joint limits; or empty, with ``start_pose``.
        start_pose: instead of ``start_configuration``, the tool centre point's pose in the world
            at the start ({xyz, rpy_deg}); the configuration is solved by collision-free IK when
            the scenario is built (deterministic; no solution is a one-line error).
        hand_squeeze: the torque limit of each finger's closing PD (Nm, or N for a prismatic
            finger), one per hand joint: the squeeze on a grasped object. Opposing fingers
            balance (a thumb facing two fingers squeezes twice as hard as each of them).
        hand_speed: the fastest each finger's set point moves when the hand opens or closes
            (rad/s, or m/s for a prismatic finger), one per hand joint: a real hand's closing
            speed, as its model's velocity limit declares it (``sct-drake setup`` writes it).
            Empty (the default): the set point jumps to open or closed and the fingers move as
            fast as their torque limit drives them.
        packages: ``{name: directory}`` added to the parser's package map, so a vendor's model
            that refers to ``package://<name>/...`` loads as shipped (the directory holds the
            package's ``package.xml``, or is its root; relative to the scenario file);
            ``package://sct_drake_models/...`` is always known.
        mount_pose: the pose of ``base_frame`` relative to ``mount_frame`` (default identity).
        end_effector_offset: the tool centre point relative to ``end_effector_frame`` (default
            identity); the shared control commands this point. The task templates' convention:
            z is the approach direction out of the palm, x the direction in which the fingers close.
        shoulder_joint: the joint from which the arm's reach is measured (the sum of the distances
            between consecutive joint origins from it to the tool centre point); default the first
            arm joint.
        wrist_joints: joints whose bodies follow the controlled EE (not watched for the
            controller-path verification of sec. VI-D); default none.
        mount_joints: joints whose bodies sit by design millimetres from their mount (not watched
            either); default none.
        hand_aperture_m: how wide an object the open hand takes (m); a task whose grasped part
            is wider is refused before activation (reason ``hand_aperture``). Default: measured
            from the model (``sct_drake.planning.grasp.hand_aperture``).
        collision_filters: pairs of robot links ``[link_a, link_b]`` whose collisions are never
            checked (simulation and planner): links of a vendor's model that overlap by design,
            such as a parallel-linkage gripper's knuckles and fingers (the URDF leaves its closed
            loop out) or a base's self-collision sub-links; default none (a URDF robot only).
        rotor_inertia: ``{joint: inertia}`` of commanded joints, the motor's inertia reflected
            through its gearbox (kg m^2, kg for a prismatic joint), for a model that leaves it
            out (``<mechanicalReduction>`` without ``drake:rotor_inertia``): set on the joint's
            actuator, gear ratio 1. A geared finger or wrist without it is a few grams of link
            inertia, on which the controllers' stiff gains are limited at the time step.

    Arm and hand joints without an actuator in the model (a URDF without ``<transmission>``) get
    one with the effort limit of the joint's ``<limit effort>``; a joint with no effort limit is
    an error naming it. Any other movable joint of the robot is passive, with or without a
    transmission (a hand's distal finger joints, say: list them in ``hand_joints`` to command
    them); ``sct-drake model`` names them.
    """

    model: str = ""
    base_frame: str = ""
    mount_frame: str = "world"
    arm_joints: list[str] = field(default_factory=list)
    end_effector_frame: str = ""
    hand_joints: list[str] = field(default_factory=list)
    hand_open: list[float] = field(default_factory=list)
    hand_closed: list[float] = field(default_factory=list)
    start_configuration: list[float] = field(default_factory=list)
    hand_squeeze: list[float] = field(default_factory=list)
    hand_speed: list[float] = field(default_factory=list)
    packages: dict[str, str] = field(default_factory=dict)
    mount_pose: Pose = field(default_factory=Pose)
    end_effector_offset: Pose = field(default_factory=Pose)
    shoulder_joint: str = ""
    wrist_joints: list[str] = field(default_factory=list)
    mount_joints: list[str] = field(default_factory=list)
    start_pose: Pose | None = None
    hand_aperture_m: float | None = None
    collision_filters: list[list[str]] = field(default_factory=list)
    rotor_inertia: dict[str, float] = field(default_factory=dict)


@dataclass
class SceneObject:
    """An object of the scene.

    Fields:
        id: a unique name; it becomes the model instance name.
        object_class: a class of the object database (``sct_drake.scene.tasks``), e.g. ``mug``,
            ``container``, ``drawer_horizontal``, ``drawer_vertical``, ``table``, ``shelf``. Objects
            whose class has a task template get that task's SCT, placed at their pose.
        model: URDF/SDF file of the object.
        pose: the pose of the model frame in the world.
        fixed: weld the model frame to the world (furniture, the drawer cabinet, the bar);
            otherwise the object is a free body resting at its pose.
    """

    id: str = ""
    object_class: str = ""
    model: str = ""
    pose: Pose = field(default_factory=Pose)
    fixed: bool = False


@dataclass
class Scenario:
    """A robot on a wheelchair, virtual walls and a scene.

    Fields:
        robot: the robot (see :class:`RobotSpec`).
        wheelchair_model: the wheelchair model, welded to the world at its origin; empty for none.
        virtual_walls_model: collision boxes around the user, welded to the world.
        virtual_walls: whether the virtual walls are added (to the simulation and the planner).
        objects: the scene objects (see :class:`SceneObject`).
        obstacles: moving obstacles played back in simulated time (``sct_drake.scene.obstacles``).
        plant_config: Drake's ``MultibodyPlantConfig`` of the simulation plant (default
            :func:`default_plant_config`); ``time_step`` in (0, 0.05] s, ``contact_model`` one of
            ``point`` (keeps contact cheap), ``hydroelastic``, ``hydroelastic_with_fallback``. The
            planner's model is kinematic and does not read it.
        joystick: where the joystick's input comes from (``sct_drake.scene.joysticks``; default
            ``!AutomatonJoystick {}``).
        driver: what the controller drives (``sct_drake.scene.drivers``; default ``!Simulated {}``,
            the plant in the same diagram; ``!TorqueLcm {}`` or ``!PandaLcm {}`` an arm over LCM).
        allow_start_in_collision: accept a start configuration in which the robot touches the
            scene, the walls or itself (otherwise a one-line error names the pair); for experiments
            that study such starts.
        control: gains, speeds and tolerances of the runtime systems and the planner
            (:class:`sct_drake.scene.settings.ControlSettings`); every field optional, with the
            documented defaults.
        mismatch: how the simulated world differs from the scenario's model (``sct_drake.scene.mismatch``;
            default ``level: none``): the ground truth's world only, never the planner's model.
    """

    robot: RobotSpec = field(default_factory=RobotSpec)
    wheelchair_model: str = ""
    virtual_walls_model: str = ""
    virtual_walls: bool = True
    objects: list[SceneObject] = field(default_factory=list)
    obstacles: list[ObstacleSpec] = field(default_factory=list)
    plant_config: MultibodyPlantConfig = field(default_factory=default_plant_config)
    joystick: JoystickSource = field(default_factory=AutomatonJoystick)
    driver: DriverConfig = field(default_factory=Simulated)
    control: ControlSettings = field(default_factory=ControlSettings)
    allow_start_in_collision: bool = False
    mismatch: Mismatch = field(default_factory=Mismatch)
    # Where the scenario came from, for error messages (set by the loader).
    source: str = "<string>"

    def object(self, object_id: str) -> SceneObject:
        for item in self.objects:
            if item.id == object_id:
                return item
        raise ScenarioError(f"{self.source}: no object with id '{object_id}'")


def load_scenario(name_or_path: str) -> Scenario:
    """Loads and validates a scenario by name (``diagrams/<name>.yaml``) or path (a file longer
    than ``sct_drake.scene.yaml_limits.MAX_YAML_BYTES`` is refused before it is read)."""
    path = scenario_path(name_or_path)
    check_yaml_file_size(path, error=ScenarioError)
    return _load(data=read_text_file(path, what="scenario (YAML)", error=ScenarioError), source=str(path))


def load_scenario_from_string(data: str, *, source: str = "<string>") -> Scenario:
    return _load(data=data, source=source)


def _load(*, data: str, source: str) -> Scenario:
    if not data.strip() or all(not line.strip() or line.lstrip().startswith("#") for line in data.splitlines()):
        raise ScenarioError(f"{source}: the scenario is empty (see the fields of sct_drake.scene.scenario.Scenario)")
    check_yaml_limits(data, source=source, error=ScenarioError)  # size, depth, values: before anything recurses
    document = load_plain(data, source=source, error=ScenarioError)  # a key given twice is refused here
    if isinstance(document, dict):
        for old, new in MOVED_FIELDS.items():
            if old in document:
                raise ScenarioError(f"{source}: field '{old}' is now '{new}' (write plant_config: {{{new.split('.')[1]}: ...}})")
    if document is not UNPARSED:  # a field of the wrong type (a scalar for a list) names the field
        mismatch = first_mismatch(Scenario, document)
        if mismatch:
            raise ScenarioError(f"{source}: {mismatch}")
    try:
        scenario = yaml_load_typed(schema=Scenario, data=data)
    except RuntimeError as error:
        message = str(error).splitlines()[0]
        if "were unknown to the schema" in message:
            fields = message.split("[", 1)[1].split("]", 1)[0]
            message = f"unknown field {fields}"
        raise ScenarioError(f"{source}: {message}") from None
    except Exception as error:  # yaml syntax errors, wrong value types
        raise ScenarioError(f"{source}: malformed scenario: " + (" ".join(str(error).split()) or type(error).__name__)) from None
    scenario.source = source
    validate_scenario(scenario)
    return fold_mimic_followers(scenario)


def validate_scenario(scenario: Scenario) -> None:
    """Checks what can be checked without building a plant (joint limits are checked by
    :func:`sct_drake.scene.plant.check_start_configuration` once the plant exists)."""
    from sct_drake.scene import tasks  # the object database; tasks knows nothing of scenarios

    source = scenario.source
    robot = scenario.robot
    packages = package_dirs(scenario)
    for name, directory in packages.items():
        if not directory.is_dir():
            raise ScenarioError(f"{source}: field 'robot.packages.{name}': not a directory: {directory}")
    resolve_model_path(robot.model, source=source, field_name="robot.model", packages=packages)
    _check_pose(robot.mount_pose, source=source, where="robot.mount_pose")
    _check_pose(robot.end_effector_offset, source=source, where="robot.end_effector_offset")
    for name in ("base_frame", "end_effector_frame"):
        if not getattr(robot, name):
            raise ScenarioError(f"{source}: field 'robot.{name}' is empty")
    if not robot.arm_joints:
        raise ScenarioError(f"{source}: field 'robot.arm_joints' is empty")
    listed: dict[str, str] = {}
    for where in ("arm_joints", "hand_joints"):
        for index, joint in enumerate(getattr(robot, where)):
            if joint in listed:
                raise ScenarioError(f"{source}: field 'robot.{where}[{index}]': joint '{joint}' is already listed in robot.{listed[joint]}")
            listed[joint] = where
    if robot.start_pose is not None:
        _check_pose(robot.start_pose, source=source, where="robot.start_pose")
        if robot.start_configuration:
            raise ScenarioError(f"{source}: fields 'robot.start_configuration' and 'robot.start_pose': give one of them, not both")
    elif len(robot.start_configuration) != len(robot.arm_joints):
        raise ScenarioError(
            f"{source}: field 'robot.start_configuration' has {len(robot.start_configuration)} values for {len(robot.arm_joints)} arm joints"
        )
    for name in ("hand_open", "hand_closed", "hand_squeeze"):
        values = getattr(robot, name)
        if len(values) != len(robot.hand_joints):
            raise ScenarioError(f"{source}: field 'robot.{name}' has {len(values)} values for {len(robot.hand_joints)} hand joints")
    for name in ("start_configuration", "hand_open", "hand_closed", "hand_squeeze"):
        if not all(math.isfinite(v) for v in getattr(robot, name)):
            raise ScenarioError(f"{source}: field 'robot.{name}' holds a value that is not finite")
    if robot.hand_aperture_m is not None and not (math.isfinite(robot.hand_aperture_m) and robot.hand_aperture_m > 0):
        raise ScenarioError(f"{source}: field 'robot.hand_aperture_m' must be a positive number of metres, got {robot.hand_aperture_m}")
    if robot.hand_speed and len(robot.hand_speed) != len(robot.hand_joints):
        raise ScenarioError(f"{source}: field 'robot.hand_speed' has {len(robot.hand_speed)} values for {len(robot.hand_joints)} hand joints")
    for index, value in enumerate(robot.hand_speed):
        if not (math.isfinite(value) and value > 0):
            raise ScenarioError(f"{source}: field 'robot.hand_speed[{index}]' must be a positive speed (rad/s or m/s), got {value}")
    for index, value in enumerate(robot.hand_squeeze):
        if value < 0:
            raise ScenarioError(f"{source}: field 'robot.hand_squeeze[{index}]' must be >= 0 (a torque or force limit), got {value}")
    if scenario.wheelchair_model:
        resolve_model_path(scenario.wheelchair_model, source=source, field_name="wheelchair_model", packages=packages)
    if scenario.virtual_walls:
        resolve_model_path(scenario.virtual_walls_model, source=source, field_name="virtual_walls_model", packages=packages)
    _check_plant_config(scenario.plant_config, source=source)
    validate_joystick(scenario.joystick, source_name=source, packages=packages)
    validate_driver(scenario.driver, source=source)
    validate_mismatch(scenario.mismatch, source=source)
    try:
        validate_control_settings(scenario.control, source=source)
    except SctDrakeError as error:
        raise ScenarioError(str(error)) from None
    seen: set[str] = set()
    for index, item in enumerate(scenario.objects):
        where = f"objects[{index}]"
        if not item.id:
            raise ScenarioError(f"{source}: field '{where}.id' is empty")
        if item.id in seen:
            raise ScenarioError(f"{source}: field '{where}.id': duplicate id '{item.id}'")
        seen.add(item.id)
        if item.object_class not in tasks.OBJECT_CLASSES:
            known = ", ".join(sorted(tasks.OBJECT_CLASSES))
            raise ScenarioError(f"{source}: field '{where}.object_class': unknown object class '{item.object_class}' (known: {known})")
        resolve_model_path(item.model, source=source, field_name=f"{where}.model", packages=packages)
        _check_pose(item.pose, source=source, where=f"{where}.pose")
    validate_obstacles(scenario)
    task = joystick_task(scenario.joystick)
    known = [item.id for item in scenario.objects if tasks.template_for_class(item.object_class) is not None]
    if task and task not in known:
        raise ScenarioError(f"{source}: field 'joystick.task': no task '{task}' in the scenario (tasks: {', '.join(known) or 'none'})")


def _check_plant_config(config: MultibodyPlantConfig, *, source: str) -> None:
    """The simulation plant's settings that Drake would refuse only once the plant is built, or
    that the discrete controllers cannot run with."""
    where = f"{source}: field 'plant_config"
    if not (0 < config.time_step <= MAX_TIME_STEP_S):
        raise ScenarioError(f"{where}.time_step' must be in (0, {MAX_TIME_STEP_S}] s, got {config.time_step}")
    for name, known in (
        ("contact_model", CONTACT_MODELS),
        ("discrete_contact_approximation", CONTACT_APPROXIMATIONS),
        ("contact_surface_representation", SURFACE_REPRESENTATIONS),
    ):
        if getattr(config, name) not in known:
            raise ScenarioError(
                f"{where}.{name}': unknown {name.replace('_', ' ')} '{getattr(config, name)}' (known: {', '.join(repr(k) for k in known)})"
            )
    for name in ("penetration_allowance", "stiction_tolerance", "sap_near_rigid_threshold"):
        value = getattr(config, name)
        if not (math.isfinite(value) and value > 0):
            raise ScenarioError(f"{where}.{name}' must be a positive number, got {value}")


def _check_pose(pose: Pose, *, source: str, where: str) -> None:
    """Three finite numbers each; a position within MAX_POSITION_M of the origin, angles within
    MAX_ANGLE_DEG of zero."""
    for name, size in (("xyz", 3), ("rpy_deg", 3)):
        values = getattr(pose, name)
        if len(values) != size or not all(math.isfinite(v) for v in values):
            raise ScenarioError(f"{source}: field '{where}.{name}' must be {size} finite numbers")
    if max(abs(v) for v in pose.xyz) > MAX_POSITION_M or math.hypot(*pose.xyz) > MAX_POSITION_M:
        distance = max(abs(v) for v in pose.xyz) if max(abs(v) for v in pose.xyz) > 1e150 else math.hypot(*pose.xyz)
        raise ScenarioError(f"{source}: field '{where}.xyz' lies {distance:.3g} m from the origin (at most {MAX_POSITION_M:g} m)")
    check_angles_deg(pose.rpy_deg, source=source, where=f"{where}.rpy_deg")


def replace(scenario: Scenario, **changes) -> Scenario:
    """A copy of ``scenario`` with some fields changed (dataclasses.replace, keeping ``source``)."""
    copy = dataclasses.replace(scenario, **changes)
    copy.source = scenario.source
    return copy


def with_state_machine(scenario: Scenario, **changes) -> Scenario:
    """A copy of ``scenario`` with fields of ``control.state_machine`` changed (a command's flags:
    ``simulate --refinement``, ``--no-recheck``)."""
    machine = dataclasses.replace(scenario.control.state_machine, **changes)
    return replace(scenario, control=dataclasses.replace(scenario.control, state_machine=machine))
