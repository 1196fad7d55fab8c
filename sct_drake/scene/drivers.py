"""What the shared-control diagram drives, as scenario data: a tagged union in the scenario's
``driver`` field, in the way Drake's hardware-station scenarios name their model drivers.

``driver: !Simulated {}`` (the default: the project's own MultibodyPlant in the same diagram),
``!TorqueLcm {}`` (any torque-controlled arm behind Drake's ``lcmt_panda_command`` /
``lcmt_panda_status`` messages, with their ``num_joints``: every actuated joint of the robot, the
fingers included) or ``!PandaLcm {}`` (the same messages with drake-franka-driver's conventions:
the driver adds gravity compensation itself, 1 kHz), ``!IiwaLcm {}`` (drake-iiwa-driver's
``lcmt_iiwa_*`` messages, 200 Hz, the torques as feed-forward) or ``!JacoLcm {}`` (a joint-velocity arm, a
Kinova's, behind Drake's ``lcmt_jaco_command`` / ``lcmt_jaco_status``: arm joint velocities and
finger positions commanded, 100 Hz; its controller is differential IK, not the impedance law).
``sct-drake run`` builds the diagram against
the LCM driver; ``sct-drake sim-driver`` stands in for the robot behind the same messages;
``simulate --through-lcm`` runs both in one process over ``memq://``. (No postponed annotations:
Drake's YAML loader reads the fields' types from the classes.)
"""

import math
import typing
from dataclasses import dataclass

from sct_drake.scene.paths import ScenarioError


@dataclass
class Simulated:
    """The project's MultibodyPlant, in the same diagram as the controller."""


@dataclass
class TorqueLcm:
    """A joint-torque arm over LCM (``lcmt_panda_command`` with ``num_joint_torque`` torques in the
    robot's actuator order; ``lcmt_panda_status`` with the robot's positions and velocities).

    Fields:
        lcm_url: the LCM bus (``memq://`` in one process; ``udpm://...`` on a lab's network).
        command_channel, status_channel: the channels.
        status_period_s (s): the driver publishes its status this often.
        command_timeout_s (s): the driver holds the arm (gravity compensation and joint damping)
            when no fresh command came for this long; the status reports it (``robot_mode`` 1).
        stale_status_s (s): the supervisor holds when no fresh status came for this long.
        driver_adds_gravity: the driver adds gravity compensation to every commanded torque (as
            Franka's does); the controller then sends its torques without it.
        estop_channel: an ``lcmt_drake_signal`` here with ``val[0]`` above 0.5 stops the arm (the
            supervisor holds it until ``val[0]`` is released and ``val[1]`` resets it).
    """

    lcm_url: str = "memq://"
    command_channel: str = "SCT_ARM_COMMAND"
    status_channel: str = "SCT_ARM_STATUS"
    status_period_s: float = 0.004
    command_timeout_s: float = 0.02
    stale_status_s: float = 0.008
    driver_adds_gravity: bool = False
    estop_channel: str = "SCT_ESTOP"


@dataclass
class PandaLcm(TorqueLcm):
    """drake-franka-driver in torque mode: its channels, 1 kHz status, gravity added by the driver.
    ``control_mode``: ``torque`` (the only one the impedance controller drives)."""

    command_channel: str = "PANDA_COMMAND"
    status_channel: str = "PANDA_STATUS"
    status_period_s: float = 0.001
    command_timeout_s: float = 0.02
    stale_status_s: float = 0.003
    driver_adds_gravity: bool = True
    control_mode: str = "torque"


@dataclass
class IiwaLcm(TorqueLcm):
    """drake-iiwa-driver's messages (``lcmt_iiwa_command`` / ``lcmt_iiwa_status``, 200 Hz, KUKA's
    controller adding gravity compensation) with the impedance controller's torques:
    ``control_mode`` ``position_and_torque`` (the torques as feed-forward on KUKA's joint impedance,
    the commanded positions the measured ones, so that its spring holds nothing against the
    torques) or ``torque``. ``num_joints``: every joint of the robot (torques per joint)."""

    command_channel: str = "IIWA_COMMAND"
    status_channel: str = "IIWA_STATUS"
    status_period_s: float = 0.005
    command_timeout_s: float = 0.02
    stale_status_s: float = 0.01
    driver_adds_gravity: bool = True
    control_mode: str = "position_and_torque"


#: The control modes of :class:`IiwaLcm` the impedance controller can drive.
IIWA_CONTROL_MODES = ("position_and_torque", "torque")


@dataclass
class JacoLcm:
    """A joint-velocity arm over LCM, as Kinova's driver takes it: ``lcmt_jaco_command`` with the
    arm's joint velocities (``num_joints``: the scenario's ``arm_joints``, in their order) and the
    fingers' positions (``num_fingers``: its ``hand_joints``), ``lcmt_jaco_status`` with the measured
    positions and velocities of both. The controller is differential IK on the interpolated pose
    (``sct_drake.control.diff_ik``) and the hold is zero velocity.

    Fields (those of :class:`TorqueLcm` mean the same), and:
        max_joint_acceleration (rad/s^2): no commanded joint velocity changes faster (the
            controller's limit and the supervisor's).
        joint_speed_fraction: the controller commands at most this fraction of each joint's
            velocity limit (the supervisor clips at the limit and holds on a measured speed above it).
        tracking_gain (1/s): the pose error's gain (the twist commanded is this times the error).
        null_space_gain (1/s): the redundant joints' pull toward the start configuration.
    """

    lcm_url: str = "memq://"
    command_channel: str = "KINOVA_JACO_COMMAND"
    status_channel: str = "KINOVA_JACO_STATUS"
    status_period_s: float = 0.01
    command_timeout_s: float = 0.05
    stale_status_s: float = 0.02
    estop_channel: str = "SCT_ESTOP"
    max_joint_acceleration: float = 2.0
    joint_speed_fraction: float = 0.8
    tracking_gain: float = 10.0
    null_space_gain: float = 1.0


#: The scenario's ``driver`` field: one of these, tagged ``!ClassName`` in YAML.
DriverConfig = typing.Union[Simulated, TorqueLcm, PandaLcm, IiwaLcm, JacoLcm]


#: LCM's transport providers (the URL's scheme).
LCM_PROVIDERS = ("memq", "udpm", "mpudpm", "tcpq", "file")


def lcm_url_problem(url: str) -> str | None:
    """Why ``url`` is not an LCM URL (``provider://...`` with a provider LCM has), or None."""
    provider, sep, _ = url.partition("://")
    if not sep:
        return f"'{url}' is not an LCM URL (provider://..., e.g. memq:// or udpm://239.255.76.67:7667?ttl=0)"
    if provider not in LCM_PROVIDERS:
        return f"unknown LCM provider '{provider}' in '{url}' (known: {', '.join(LCM_PROVIDERS)})"
    return None


def is_lcm(driver) -> bool:
    """Whether the driver is reached over LCM (not the plant in the same diagram)."""
    return isinstance(driver, (TorqueLcm, JacoLcm))


def is_velocity(driver) -> bool:
    """Whether the driver takes joint velocities (its controller is differential IK)."""
    return isinstance(driver, JacoLcm)


def validate_driver(driver, *, source: str) -> None:
    """Raises :class:`ScenarioError` naming ``driver.<field>`` for a period or timeout that is not a
    positive finite number, a timeout shorter than two status periods, an empty channel or URL, or
    a control mode the controller cannot drive."""
    if not is_lcm(driver):
        return
    where = f"{source}: field 'driver"
    for name in ("status_period_s", "command_timeout_s", "stale_status_s"):
        value = getattr(driver, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ScenarioError(f"{where}.{name}' must be a positive number of seconds, got {value}")
    for name in ("stale_status_s", "command_timeout_s"):
        if getattr(driver, name) < 2 * driver.status_period_s:
            raise ScenarioError(
                f"{where}.{name}' must be at least two status periods ({2 * driver.status_period_s:g} s), got {getattr(driver, name)}"
            )
    for name in ("lcm_url", "command_channel", "status_channel", "estop_channel"):
        if not getattr(driver, name):
            raise ScenarioError(f"{where}.{name}' is empty")
    problem = lcm_url_problem(driver.lcm_url)
    if problem:
        raise ScenarioError(f"{where}.lcm_url': {problem}")
    channels = [driver.command_channel, driver.status_channel, driver.estop_channel]
    if len(set(channels)) < len(channels):
        raise ScenarioError(f"{where}': the command, status and e-stop channels must differ, got {', '.join(channels)}")
    if isinstance(driver, JacoLcm):
        for name in ("max_joint_acceleration", "tracking_gain", "null_space_gain"):
            value = getattr(driver, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ScenarioError(f"{where}.{name}' must be a positive number, got {value}")
        if not (isinstance(driver.joint_speed_fraction, (int, float)) and 0 < driver.joint_speed_fraction <= 1):
            raise ScenarioError(f"{where}.joint_speed_fraction' must be in (0, 1], got {driver.joint_speed_fraction}")
        if driver.tracking_gain * driver.status_period_s > 1.0:
            raise ScenarioError(
                f"{where}.tracking_gain' times status_period_s must be at most 1 (a stable discrete loop), got {driver.tracking_gain * driver.status_period_s:g}"
            )
    if isinstance(driver, IiwaLcm) and driver.control_mode not in IIWA_CONTROL_MODES:
        raise ScenarioError(f"{where}.control_mode': !IiwaLcm takes {' or '.join(IIWA_CONTROL_MODES)}, got '{driver.control_mode}'")
    if isinstance(driver, PandaLcm) and driver.control_mode != "torque":
        raise ScenarioError(f"{where}.control_mode': the impedance controller drives 'torque' only, got '{driver.control_mode}'")
