"""An LCM log of a run (``simulate --through-lcm --lcm-log``, or ``lcm-logger`` beside ``sct-drake
run``) read back: its driver streams decoded with Drake's message types (rates, joint counts, and
for a joint-velocity arm every command against the supervisor's limits), and the Meshcat replay
of the robot's measured positions, the page ``simulate --html`` writes.

The log carries the driver's messages only: the robot's joints move as its status says, the objects
stay where the scenario puts them (nothing in the log says where they went).
"""

from __future__ import annotations

from pathlib import Path

import drake
import lcm
import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import DiagramBuilder

from sct_drake.control.diff_ik import speed_problem
from sct_drake.errors import OptionError
from sct_drake.scene.drivers import IiwaLcm, TorqueLcm, is_lcm, is_velocity
from sct_drake.scene.plant import SceneHandles, add_scene, make_control_plant
from sct_drake.scene.scenario import Scenario
from sct_drake.station.diagram import add_visualization

#: The first four bytes of every event of an LCM log (``lcm-logger``'s format).
LCM_SYNC = bytes.fromhex("EDA1DA01")
#: Replay frames at most this often (s of the run): Meshcat's own recording rate.
FRAME_PERIOD_S = 1.0 / 64


def read_events(path: str | Path) -> list[tuple[int, str, bytes]]:
    """``(timestamp us, channel, data)`` of every event of the LCM log at ``path``; an
    :class:`OptionError` naming the file when it is missing, not an LCM log or holds no event."""
    path = Path(path)
    try:
        with path.open("rb") as file:
            head = file.read(4)
    except OSError as problem:
        raise OptionError(f"{path}: cannot read the LCM log: {problem.strerror or problem}") from None
    if head != LCM_SYNC:
        raise OptionError(f"{path}: not an LCM log (no LCM event header)")
    log = lcm.EventLog(str(path), "r")
    try:
        events = [(event.timestamp, event.channel, event.data) for event in log]
    except (OSError, ValueError) as problem:
        raise OptionError(f"{path}: not a readable LCM log: {problem}") from None
    finally:
        log.close()
    if not events:
        raise OptionError(f"{path}: the LCM log holds no event")
    return events


def driver_of(scenario: Scenario):
    """The driver block whose messages a run of ``scenario`` through LCM sends (``!TorqueLcm {}``
    where it names none, as ``simulate --through-lcm`` takes it)."""
    return scenario.driver if is_lcm(scenario.driver) else TorqueLcm()


def message_types(driver):
    """``(status type, command type)`` of the driver block's messages."""
    if is_velocity(driver):
        return drake.lcmt_jaco_status, drake.lcmt_jaco_command
    if isinstance(driver, IiwaLcm):
        return drake.lcmt_iiwa_status, drake.lcmt_iiwa_command
    return drake.lcmt_panda_status, drake.lcmt_panda_command


def decoded(events, channel: str, lcm_type, *, path) -> list:
    """The messages of ``channel`` decoded as ``lcm_type``; an :class:`OptionError` naming the
    channel where one is not of that type."""
    messages = []
    for _, name, data in events:
        if name == channel:
            try:
                messages.append(lcm_type.decode(data))
            except ValueError:
                raise OptionError(f"{path}: a message on channel {channel} is not an {lcm_type.__name__}") from None
    return messages


def stream(messages, count_field: str) -> dict:
    """A stream's ``messages``, ``rate_hz`` (from the messages' own utime) and the joint counts it carries."""
    utimes = np.array([m.utime for m in messages], dtype=float)
    span = (utimes[-1] - utimes[0]) * 1e-6 if len(utimes) > 1 else 0.0
    return {
        "messages": len(messages),
        "rate_hz": round((len(messages) - 1) / span, 3) if span > 0 else None,
        count_field: sorted({int(getattr(m, count_field)) for m in messages}),
    }


def status_positions(message, handles: SceneHandles) -> np.ndarray:
    """The robot's positions (its own order) in a status of its driver."""
    if isinstance(message, drake.lcmt_jaco_status):
        from sct_drake.station.lcm_jaco import status_positions as jaco_positions

        return jaco_positions(message, handles)
    if isinstance(message, drake.lcmt_iiwa_status):
        return np.asarray(message.joint_position_measured, dtype=float)
    return np.asarray(message.joint_position, dtype=float)


def command_limits(statuses, commands, scenario: Scenario, driver) -> dict:
    """For a joint-velocity arm: the largest ratio of every command's joint speeds, of their change
    from the previous command and of the TCP speed (at the last status before it) to the
    supervisor's limits, and the commands that broke one."""
    control = make_control_plant(scenario)
    plant, frame = control.plant, control.end_effector_frame
    context = plant.CreateDefaultContext()
    speeds = plant.GetVelocityUpperLimits()[control.arm_velocity_indices]
    step = driver.max_joint_acceleration * driver.status_period_s
    tcp_limit = scenario.control.supervisor.max_tcp_speed
    status_times = np.array([s.utime for s in statuses])
    worst = {"speed": 0.0, "acceleration": 0.0, "tcp": 0.0}
    broken, v_last = 0, np.zeros(len(speeds))
    for command in commands:
        v = np.asarray(command.joint_velocity, dtype=float)
        before = np.searchsorted(status_times, command.utime, side="right") - 1
        tcp = 0.0
        if before >= 0:
            plant.SetPositions(context, status_positions(statuses[before], control))
            J = plant.CalcJacobianTranslationalVelocity(context, JacobianWrtVariable.kV, frame, np.zeros(3), plant.world_frame(), plant.world_frame())
            tcp = float(np.linalg.norm(J[:, control.arm_velocity_indices] @ v))
        worst["speed"] = max(worst["speed"], float(np.max(np.abs(v) / speeds)))
        worst["acceleration"] = max(worst["acceleration"], float(np.max(np.abs(v - v_last))) / step)
        worst["tcp"] = max(worst["tcp"], tcp / tcp_limit)
        if speed_problem(v, v_last, speeds, driver.max_joint_acceleration, driver.status_period_s) or tcp > tcp_limit * (1 + 1e-9):
            broken += 1
        v_last = v
    return {"commands": len(commands), "outside_limits": broken, **{f"max_{k}_ratio": round(r, 6) for k, r in worst.items()}}


def command_count(driver) -> str:
    """The command message's field that counts its joints (or torques)."""
    if is_velocity(driver):
        return "num_joints"
    return "num_torques" if isinstance(driver, IiwaLcm) else "num_joint_torque"


def log_report(events, scenario: Scenario, *, path) -> dict:
    """The driver's streams in ``events`` (``status``, ``command``: messages, rate, joint counts;
    ``limits`` for a joint-velocity arm) and the driver's own rate; an :class:`OptionError` when
    the log has no status on the driver's status channel."""
    driver = driver_of(scenario)
    status_type, command_type = message_types(driver)
    statuses = decoded(events, driver.status_channel, status_type, path=path)
    if not statuses:
        channels = sorted({name for _, name, _ in events})
        raise OptionError(f"{path}: no status on channel {driver.status_channel} (the log's channels: {', '.join(channels)})")
    commands = decoded(events, driver.command_channel, command_type, path=path)
    joints = "num_joints"
    report = {
        "driver": type(driver).__name__,
        "driver_rate_hz": round(1.0 / driver.status_period_s, 3),
        "status": {"channel": driver.status_channel, **stream(statuses, joints)},
        "command": {"channel": driver.command_channel, **stream(commands, command_count(driver))} if commands else None,
    }
    if is_velocity(driver) and commands:
        report["limits"] = command_limits(statuses, commands, scenario, driver)
    return report, statuses


def write_replay(scenario: Scenario, statuses, html: str | Path) -> dict:
    """The Meshcat replay of the robot at its measured positions (a frame every
    :data:`FRAME_PERIOD_S` of the run, the time of the status's utime from the first) written to
    ``html``; ``{frames, duration_s}``."""
    builder = DiagramBuilder()
    handles, scene_graph = add_scene(builder, scenario)
    meshcat = Meshcat(MeshcatParams(host="127.0.0.1", port=0))  # this machine only
    visualizer = add_visualization(builder, scene_graph, meshcat)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant, robot = handles.plant, handles.robot
    plant_context = plant.GetMyMutableContextFromRoot(context)
    start = statuses[0].utime
    visualizer.StartRecording(set_transforms_while_recording=False)
    frames, last = 0, -np.inf
    for message in statuses:
        t = (message.utime - start) * 1e-6
        if t - last < FRAME_PERIOD_S - 1e-9 and message is not statuses[-1]:
            continue
        q = status_positions(message, handles)
        if q.shape != (plant.num_positions(robot),) or not np.all(np.isfinite(q)):
            continue  # a status the supervisor would not trust: no frame
        context.SetTime(t)
        plant.SetPositions(plant_context, robot, q)
        diagram.ForcedPublish(context)
        frames, last = frames + 1, t
    visualizer.StopRecording()
    visualizer.PublishRecording()
    Path(html).write_text(meshcat.StaticHtml())
    return {"frames": frames, "duration_s": round(last, 6)}
