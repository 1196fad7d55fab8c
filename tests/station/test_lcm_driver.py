"""An arm behind Drake's LCM driver convention, over the in-process bus only (``memq://``): the
message adapters and the simulated driver's watchdog on their own, then whole runs through the
driver against the same runs with the plant in the diagram, and each fault ending in a hold."""

import math

import drake
import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator

from sct_drake.scene.drivers import IiwaLcm, PandaLcm, TorqueLcm
from sct_drake.scene.joysticks import ExternalJoystick
from sct_drake.scene.scenario import ScenarioError, load_scenario, load_scenario_from_string, replace
from sct_drake.station.diagram import MakeSharedControlDiagram
from sct_drake.station.lcm_driver import DriverWatchdog, MeasuredSceneState, MessageUtime
from sct_drake.station.lcm_estop import EstopSignal
from sct_drake.station.sim_driver import MakeSimDriverDiagram

MUG = load_scenario("mug_table")


def test_message_utime_is_nan_until_a_message_with_joints_arrives():
    system = MessageUtime(drake.lcmt_panda_status, "num_joints")
    context = system.CreateDefaultContext()
    empty = drake.lcmt_panda_status()
    empty.utime = 5
    system.get_input_port().FixValue(context, AbstractValue.Make(empty))
    assert math.isnan(system.get_output_port().Eval(context)[0])
    status = drake.lcmt_panda_status()
    status.utime, status.num_joints = 4000, 2
    system.get_input_port().FixValue(context, AbstractValue.Make(status))
    assert system.get_output_port().Eval(context)[0] == 4000.0


def test_the_measured_scene_state_puts_the_robot_in_and_leaves_the_objects_where_the_scenario_puts_them():
    from pydrake.multibody.plant import MultibodyPlant

    from sct_drake.scene.plant import populate_plant

    model = populate_plant(MultibodyPlant(time_step=0.0), MUG)
    system = MeasuredSceneState(model)
    context = system.CreateDefaultContext()
    plant, robot = model.plant, model.robot
    n = plant.num_positions(robot)
    x_robot = np.concatenate([np.linspace(0.1, 0.5, n), np.full(n, 0.01)])
    system.get_input_port().FixValue(context, x_robot)
    full = system.get_output_port().Eval(context)
    scratch = plant.CreateDefaultContext()
    default = plant.GetPositionsAndVelocities(scratch).copy()
    plant.SetPositionsAndVelocities(scratch, full)
    np.testing.assert_allclose(plant.GetPositionsAndVelocities(scratch, robot), x_robot)
    mug = model.objects["mug"]
    np.testing.assert_allclose(plant.GetPositions(scratch, mug), plant.GetPositions(plant.CreateDefaultContext(), mug))
    assert full.shape == default.shape


@pytest.mark.parametrize(("values", "expected"), [([], (0.0, 0.0)), ([1.0], (1.0, 0.0)), ([0.0, 1.0], (0.0, 1.0)), ([math.nan, 1.0], (1.0, 1.0))])
def test_the_estop_signal_reads_press_and_reset_and_a_non_finite_value_presses(values, expected):
    system = EstopSignal()
    context = system.CreateDefaultContext()
    signal = drake.lcmt_drake_signal()
    signal.dim, signal.val, signal.coord = len(values), list(values), [""] * len(values)
    system.get_input_port().FixValue(context, AbstractValue.Make(signal))
    assert (system.GetOutputPort("estop").Eval(context)[0], system.GetOutputPort("reset").Eval(context)[0]) == expected


class WatchdogBench:
    def __init__(self, adds_gravity: bool = False):
        built = MakeSimDriverDiagram(MUG, lcm_url="memq://")
        self.handles = built.handles
        self.system = DriverWatchdog(built.handles, period=0.004, timeout=0.02, joint_damping=2.0, adds_gravity=adds_gravity)
        self.context = self.system.CreateDefaultContext()
        plant, robot = built.handles.plant, built.handles.robot
        self.q = plant.GetPositions(plant.CreateDefaultContext(), robot)
        self.n_act = self.system.GetInputPort("torque").size()
        self.system.GetInputPort("torque").FixValue(self.context, np.full(self.n_act, 0.25))
        self.system.GetInputPort("robot_state").FixValue(self.context, np.concatenate([self.q, np.zeros(len(self.q))]))
        self.system.GetInputPort("command_utime").FixValue(self.context, [math.nan])
        self.simulator = Simulator(self.system, self.context)

    def command(self, utime):
        self.system.GetInputPort("command_utime").FixValue(self.context, [float(utime)])

    def advance(self, t):
        self.simulator.AdvanceTo(t)
        return self.system.GetOutputPort("actuation").Eval(self.context), self.system.GetOutputPort("summary").Eval(self.context)

    def compensation(self):
        return self.system._compensation(self.context)[0]


def test_the_simulated_driver_passes_fresh_commands_and_holds_gravity_when_they_stop():
    bench = WatchdogBench()
    actuation, summary = bench.advance(0.0)
    assert summary["holding"]  # no command yet
    for k in range(1, 6):
        bench.command(k * 4000)
        actuation, summary = bench.advance(k * 0.004)
    assert not summary["holding"]
    np.testing.assert_allclose(actuation, 0.25)
    stopped = bench.context.get_time()
    for k in range(1, 10):
        actuation, summary = bench.advance(stopped + k * 0.004)
        if summary["holding"]:
            break
    assert summary["holding"] and summary["timeouts"] == 1
    assert bench.context.get_time() - stopped <= 0.02 + 0.004 + 1e-9  # the timeout and one period
    np.testing.assert_allclose(actuation, np.clip(bench.compensation(), -bench.system._effort, bench.system._effort), atol=1e-9)


def test_a_driver_that_adds_gravity_adds_it_to_every_command():
    bench = WatchdogBench(adds_gravity=True)
    bench.command(4000)
    actuation, _ = bench.advance(0.004)
    np.testing.assert_allclose(actuation, np.clip(0.25 + bench.compensation(), -bench.system._effort, bench.system._effort), atol=1e-9)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("driver: !TorqueLcm {status_period_s: 0}", r"field 'driver.status_period_s' must be a positive number of seconds, got 0"),
        ("driver: !TorqueLcm {status_period_s: 0.004, stale_status_s: 0.005}", r"field 'driver.stale_status_s' must be at least two status periods"),
        ("driver: !TorqueLcm {status_channel: SCT_ARM_COMMAND}", r"the command, status and e-stop channels must differ"),
        ("driver: !PandaLcm {control_mode: velocity}", r"field 'driver.control_mode': the impedance controller drives 'torque' only"),
        ("driver: !TorqueLcm {lcm_url: ''}", r"field 'driver.lcm_url' is empty"),
    ],
)
def test_a_bad_driver_block_is_refused_naming_its_field(text, message):
    with pytest.raises(ScenarioError, match=message):
        load_scenario_from_string(open(MUG.source).read() + "\n" + text + "\n", source=MUG.source)


def test_the_driver_block_loads_each_tag():
    text = open(MUG.source).read()
    assert load_scenario_from_string(text + "\ndriver: !PandaLcm {}\n", source=MUG.source).driver == PandaLcm()
    assert load_scenario_from_string(text + "\ndriver: !TorqueLcm {status_period_s: 0.002}\n", source=MUG.source).driver.status_period_s == 0.002


# --- whole runs over memq:// ---------------------------------------------------------------------


def _ee_path(scenario, until: float, *, step: float = 0.1):
    """The EE's positions every ``step`` of a run of ``scenario`` with the Automaton, and the states."""
    built = MakeSharedControlDiagram(scenario)
    simulator = Simulator(built.diagram)
    root = simulator.get_mutable_context()
    built.initialize(root)
    plant_context = built.handles.plant.GetMyContextFromRoot(root)
    path = []
    for t in np.arange(step, until + 1e-9, step):
        simulator.AdvanceTo(t)
        path.append(built.handles.end_effector_frame.CalcPoseInWorld(plant_context).translation())
    status = built.diagram.GetOutputPort("status").Eval(root)
    return np.array(path), list(status["visited"]), built, root


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "driver"),
    [
        ("mug_table", TorqueLcm()),
        ("mug_table", PandaLcm()),
        ("mug_table", IiwaLcm()),
        ("mug_table", IiwaLcm(control_mode="torque")),
        ("container_shelf_jaco2", TorqueLcm()),
    ],
)
def test_a_run_through_the_driver_follows_the_run_with_the_plant_in_the_diagram_within_5_mm(name, driver):
    scenario = load_scenario(name)
    direct, direct_states, _, _ = _ee_path(scenario, 6.0)
    through, through_states, built, root = _ee_path(replace(scenario, driver=driver), 6.0)
    assert through_states == direct_states
    assert np.max(np.linalg.norm(through - direct, axis=1)) < 0.005
    summary = built.diagram.GetOutputPort("supervisor").Eval(root)
    assert summary["holds"] == 0 and summary["holding"] == "none"


def _publish_status(bus, channel, q, v, utime):
    status = drake.lcmt_panda_status()
    status.utime, status.num_joints = int(utime), len(q)
    for name in ("joint_position", "joint_position_desired"):
        setattr(status, name, list(q))
    status.joint_velocity = list(v)
    for name in ("joint_velocity_desired", "joint_acceleration_desired", "joint_torque", "joint_torque_desired", "joint_torque_external"):
        setattr(status, name, [0.0] * len(q))
    bus.Publish(channel, status.encode())


@pytest.mark.slow
@pytest.mark.parametrize("fault", ["stops", "nan"])
def test_a_status_stream_that_stops_or_turns_nan_ends_in_a_hold_within_three_status_periods(fault):
    driver = TorqueLcm()
    built = MakeSharedControlDiagram(replace(MUG, driver=driver, joystick=ExternalJoystick()), sim_driver=False)
    simulator = Simulator(built.diagram)
    root = simulator.get_mutable_context()
    for name in ("joystick_axes", "joystick_buttons", "joystick_guide"):
        port = built.diagram.GetInputPort(name)
        port.FixValue(root, np.zeros(port.size()))
    plant, robot = built.handles.plant, built.handles.robot
    q = plant.GetPositions(plant.CreateDefaultContext(), robot)
    period = driver.status_period_s
    for k in range(50):
        _publish_status(built.lcm, driver.status_channel, q, np.zeros(len(q)), k * period * 1e6)
        simulator.AdvanceTo(k * period + 1e-6)
    assert built.diagram.GetOutputPort("supervisor").Eval(root)["holding"] == "none"
    fault_at = simulator.get_context().get_time()
    for k in range(50, 60):
        if fault == "nan":
            _publish_status(built.lcm, driver.status_channel, q * np.nan, np.zeros(len(q)), k * period * 1e6)
        simulator.AdvanceTo(k * period + 1e-6)
        if built.diagram.GetOutputPort("supervisor").Eval(root)["holding"] != "none":
            break
    held = built.diagram.GetOutputPort("supervisor").Eval(root)["holding"]
    assert held == ("stale_status" if fault == "stops" else "status_nonfinite")
    assert simulator.get_context().get_time() - fault_at <= 3 * period + 1e-9


@pytest.mark.slow
def test_with_no_controller_the_simulated_driver_holds_the_arm_where_it_started():
    built = MakeSimDriverDiagram(MUG, lcm_url="memq://")
    simulator = Simulator(built.diagram)
    root = simulator.get_mutable_context()
    plant_context = built.handles.plant.GetMyContextFromRoot(root)
    frame = built.handles.end_effector_frame
    start = frame.CalcPoseInWorld(plant_context).translation()
    simulator.AdvanceTo(2.0)
    summary = built.diagram.GetOutputPort("driver").Eval(root)
    assert summary["holding"] and summary["held_s"] >= 2.0 - 0.004
    assert np.linalg.norm(frame.CalcPoseInWorld(plant_context).translation() - start) < 0.01


@pytest.mark.slow
def test_the_estop_on_its_channel_stops_an_active_task_and_a_reset_lets_it_go_on():
    driver = TorqueLcm()
    built = MakeSharedControlDiagram(replace(MUG, driver=driver))
    simulator = Simulator(built.diagram)
    root = simulator.get_mutable_context()
    built.initialize(root)
    simulator.AdvanceTo(1.0)
    assert built.diagram.GetOutputPort("status").Eval(root)["mode"] == "ACTIVE"

    def signal(estop, reset):
        message = drake.lcmt_drake_signal()
        message.dim, message.val, message.coord = 2, [estop, reset], ["estop", "reset"]
        built.lcm.Publish(driver.estop_channel, message.encode())

    signal(1.0, 0.0)
    simulator.AdvanceTo(1.5)
    plant_context = built.handles.plant.GetMyContextFromRoot(root)
    frame = built.handles.end_effector_frame
    stopped = frame.CalcPoseInWorld(plant_context).translation()
    simulator.AdvanceTo(2.5)
    summary = built.diagram.GetOutputPort("supervisor").Eval(root)
    assert summary["holding"] == "estop" and summary["estops"] == 1
    assert np.linalg.norm(frame.CalcPoseInWorld(plant_context).translation() - stopped) < 0.01  # held where it stopped
    signal(0.0, 1.0)
    simulator.AdvanceTo(12.0)
    status = built.diagram.GetOutputPort("status").Eval(root)
    assert built.diagram.GetOutputPort("supervisor").Eval(root)["holding"] == "none" and status["completed"]


@pytest.mark.slow
@pytest.mark.parametrize("clock", ["diagram", "wall"])
def test_the_controller_and_the_simulated_driver_as_two_diagrams_on_one_bus_complete_the_mug_task(clock):
    from pydrake.lcm import DrakeLcm

    bus = DrakeLcm("memq://")  # one bus, two simulators: the two processes of a lab's rehearsal, in one
    scenario = replace(MUG, driver=TorqueLcm())
    robot_side = MakeSimDriverDiagram(scenario, lcm=bus)
    # "wall": stamped as sct-drake run stamps them for a real driver (sct_drake.station.lcm_stamp)
    controller = MakeSharedControlDiagram(scenario, sim_driver=False, lcm=bus, command_clock=clock)
    robot_sim, control_sim = Simulator(robot_side.diagram), Simulator(controller.diagram)
    plant_context = robot_side.handles.plant.GetMyContextFromRoot(robot_sim.get_mutable_context())
    q0 = robot_side.handles.plant.GetPositions(plant_context, robot_side.handles.robot)
    controller.initialize(control_sim.get_mutable_context(), q_robot=q0)
    status = controller.diagram.GetOutputPort("status")
    t = 0.0
    while t < 12.0 and not status.Eval(control_sim.get_context())["completed"]:
        t += 0.001
        robot_sim.AdvanceTo(t)
        control_sim.AdvanceTo(t)
    assert status.Eval(control_sim.get_context())["completed"]
    mug = robot_side.handles.plant.GetPositions(plant_context, robot_side.handles.objects["mug"])
    start = robot_side.handles.plant.GetPositions(robot_side.handles.plant.CreateDefaultContext(), robot_side.handles.objects["mug"])
    assert mug[6] - start[6] > 0.05  # the real mug (the driver's plant) was lifted, not the controller's idea of it
    assert controller.diagram.GetOutputPort("supervisor").Eval(control_sim.get_context())["holds"] == 0


@pytest.mark.slow
def test_the_lcm_log_of_a_run_holds_both_streams_at_the_drivers_rate_every_command_within_the_limits(tmp_path, capsys):
    import json

    from sct_drake.cli import main
    from sct_drake.station.lcm_log import read_log

    log = tmp_path / "mug.lcmlog"
    assert main(["simulate", "mug_table", "--through-lcm", "--lcm-log", str(log), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["success"] and report["lcm_log"]["path"] == str(log) and report["supervisor"]["holds"] == 0
    assert report["period_ms"]["n"] > 1000
    events = read_log(log)
    driver = TorqueLcm()
    status = [(t, drake.lcmt_panda_status.decode(data)) for t, channel, data in events if channel == driver.status_channel]
    commands = [(t, drake.lcmt_panda_command.decode(data)) for t, channel, data in events if channel == driver.command_channel]
    built = MakeSimDriverDiagram(MUG, lcm_url="memq://")
    plant, robot = built.handles.plant, built.handles.robot
    effort = np.array([plant.get_joint_actuator(i).effort_limit() for i in plant.GetJointActuatorIndices(robot)])
    for stream, period in ((status, driver.status_period_s), (commands, 0.004)):
        times = np.array([t for t, _ in stream]) * 1e-6
        rate = (len(times) - 1) / (times[-1] - times[0])
        assert abs(rate * period - 1.0) < 0.05
    assert {message.num_joints for _, message in status} == {plant.num_positions(robot)}
    assert {message.num_joint_torque for _, message in commands} == {len(effort)}
    assert all(np.all(np.abs(message.joint_torque) <= effort + 1e-9) for _, message in commands)


@pytest.mark.slow
def test_run_without_a_driver_answering_says_so_in_one_line_and_sim_driver_alone_holds_the_arm(tmp_path, capsys):
    import json

    from sct_drake.cli import main

    scenario = tmp_path / "mug_lcm.yaml"
    scenario.write_text(open(MUG.source).read() + "\ndriver: !TorqueLcm {}\n")
    assert main(["run", str(scenario), "--wait", "0.2"]) == 2
    assert "no status on channel SCT_ARM_STATUS of memq:// within 0.2 s" in capsys.readouterr().err
    assert main(["run", "mug_table"]) == 2
    assert "run drives an arm over LCM" in capsys.readouterr().err
    assert main(["sim-driver", str(scenario), "--duration", "0.3", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["holding"] and summary["timeouts"] == 0 and summary["held_s"] >= 0.29


def test_the_abort_button_held_a_second_presses_the_estop_and_a_short_press_does_not():
    from sct_drake.station.lcm_estop import ABORT_HOLD_ESTOP_S, EstopFromAbort

    system = EstopFromAbort(period=0.01)
    context = system.CreateDefaultContext()
    system.GetInputPort("channel_estop").FixValue(context, [0.0])
    system.GetInputPort("abort").FixValue(context, [1.0])
    simulator = Simulator(system, context)
    simulator.AdvanceTo(ABORT_HOLD_ESTOP_S * 0.5)
    assert system.GetOutputPort("estop").Eval(context)[0] == 0.0  # a press: the task is aborted, the arm not stopped
    simulator.AdvanceTo(ABORT_HOLD_ESTOP_S + 0.02)
    assert system.GetOutputPort("estop").Eval(context)[0] == 1.0
    system.GetInputPort("abort").FixValue(context, [0.0])
    simulator.AdvanceTo(ABORT_HOLD_ESTOP_S + 0.05)
    assert system.GetOutputPort("estop").Eval(context)[0] == 0.0  # released: the supervisor's latch keeps the stop
    system.GetInputPort("channel_estop").FixValue(context, [1.0])
    assert system.GetOutputPort("estop").Eval(context)[0] == 1.0  # the channel presses it at once


@pytest.mark.slow
def test_holding_abort_on_the_joystick_stops_the_arm_over_lcm_until_the_channel_resets_it():
    driver = TorqueLcm()
    built = MakeSharedControlDiagram(replace(MUG, driver=driver, joystick=ExternalJoystick()))
    simulator = Simulator(built.diagram)
    root = simulator.get_mutable_context()
    built.initialize(root)
    axes, buttons, guide = (built.diagram.GetInputPort(n) for n in ("joystick_axes", "joystick_buttons", "joystick_guide"))
    axes.FixValue(root, [0.0, 0.0, 0.0])
    guide.FixValue(root, [0.0])
    buttons.FixValue(root, [0.0, 1.0])  # abort held
    simulator.AdvanceTo(0.5)
    assert built.diagram.GetOutputPort("supervisor").Eval(root)["holding"] == "none"
    simulator.AdvanceTo(1.2)
    summary = built.diagram.GetOutputPort("supervisor").Eval(root)
    assert summary["holding"] == "estop" and summary["estops"] == 1
    buttons.FixValue(root, [0.0, 0.0])
    simulator.AdvanceTo(1.5)
    assert built.diagram.GetOutputPort("supervisor").Eval(root)["holding"] == "estop"  # latched
    message = drake.lcmt_drake_signal()
    message.dim, message.val, message.coord = 2, [0.0, 1.0], ["estop", "reset"]
    built.lcm.Publish(driver.estop_channel, message.encode())
    simulator.AdvanceTo(1.7)
    assert built.diagram.GetOutputPort("supervisor").Eval(root)["holding"] == "none"
