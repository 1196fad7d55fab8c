"""``sct-drake bench --loop``: what the closed loop costs above the physics, measured in one run.

Per scenario: the shared-control run (the Automaton, every system of the diagram), then a
plant-only loop of the same scene (the same MultibodyPlant, contact model and time step) for the
same simulated time, its robot driven by Drake's C++ ``PidController`` along the joint trajectory
the shared-control run took. Both are timed by the process's CPU clock; ``overhead_ratio`` is
CPU per simulated second of the closed loop over that of the plant-only loop. A third loop, the
plant-only one with one Python LeafSystem that does nothing in a periodic update at the plant's
time step, is the floor of any design with a Python system at the plant's rate
(``python_floor_*``).
"""

from __future__ import annotations

import time

import numpy as np

#: The closed-loop scenarios timed by default.
LOOP_SCENARIOS = ("mug_table", "container_shelf", "drawer_h", "drawer_v", "mug_table_jaco2", "container_shelf_jaco2")
#: How often the trajectory of the shared-control run is sampled for the plant-only loop (s).
SAMPLE_S = 0.02


def closed_loop(scenario, *, time_limit: float = 40.0):
    """The shared-control run with the Automaton until its task completes (and its success could
    be judged: 2 s more) or ``time_limit``: ``(cpu s, simulated s, times, robot positions)``, the
    positions sampled every SAMPLE_S; the CPU counts the simulator's steps only."""
    from pydrake.systems.analysis import Simulator

    from sct_drake.station.diagram import MakeSharedControlDiagram

    built = MakeSharedControlDiagram(scenario)
    simulator = Simulator(built.diagram)
    root = simulator.get_mutable_context()
    built.initialize(root)
    plant, robot = built.handles.plant, built.handles.robot
    plant_context = plant.GetMyContextFromRoot(root)
    status = built.diagram.GetOutputPort("status")
    times, positions = [0.0], [plant.GetPositions(plant_context, robot).copy()]
    cpu, t, completed_at = 0.0, 0.0, None
    while t < time_limit - 1e-9 and (completed_at is None or t < completed_at + 2.0):
        t = min(t + SAMPLE_S, time_limit)
        started = time.process_time()
        simulator.AdvanceTo(t)
        cpu += time.process_time() - started
        times.append(t)
        positions.append(plant.GetPositions(plant_context, robot).copy())
        if completed_at is None and status.Eval(root)["completed"]:
            completed_at = t
    return cpu, t, np.array(times), np.array(positions), completed_at is not None


def _no_op_system(period: float):
    """A Python LeafSystem whose periodic discrete update at ``period`` does nothing: what one
    Python system at that rate costs the Simulator (the pydrake trampoline, its event), no work."""
    from pydrake.systems.framework import LeafSystem

    system = LeafSystem()
    system.DeclareDiscreteState(1)
    system.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, lambda context, discrete_state: None)
    return system


def plant_only_cpu(scenario, times: np.ndarray, positions: np.ndarray | None, *, python_no_op: bool = False) -> float:
    """CPU seconds of the plant-only loop over ``times[-1]`` simulated seconds (``positions``
    None: the robot held at its start; ``python_no_op``: with one no-op Python system updated at
    the plant's time step)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.controllers import PidController
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import MatrixGain, TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from sct_drake.planning.ik import resolve_start_pose
    from sct_drake.scene.plant import add_scene

    scenario = resolve_start_pose(scenario)
    builder = DiagramBuilder()
    handles, _ = add_scene(builder, scenario)
    plant, robot = handles.plant, handles.robot
    n = plant.num_positions(robot)
    if positions is None:  # held at the start
        positions = np.tile(plant.GetPositionsFromArray(robot, plant.GetDefaultPositions()), (len(times), 1))
    trajectory = PiecewisePolynomial.FirstOrderHold(times, positions.T)
    desired = builder.AddNamedSystem("desired", TrajectorySource(trajectory, output_derivative_order=1))
    kp = np.full(n, 100.0)
    pid = builder.AddNamedSystem("pid", PidController(kp, np.zeros(n), 2.0 * np.sqrt(kp)))
    B = plant.MakeActuationMatrix()
    velocities = plant.GetVelocitiesFromArray(robot, np.arange(plant.num_velocities(), dtype=float)).astype(int)
    actuators = [int(i) for i in plant.GetJointActuatorIndices(robot)]
    to_actuators = builder.AddNamedSystem("to_actuators", MatrixGain(B[np.ix_(velocities, actuators)].T))
    builder.Connect(plant.get_state_output_port(robot), pid.get_input_port_estimated_state())
    builder.Connect(desired.get_output_port(), pid.get_input_port_desired_state())
    builder.Connect(pid.get_output_port_control(), to_actuators.get_input_port())
    builder.Connect(to_actuators.get_output_port(), plant.get_actuation_input_port(robot))
    if python_no_op:
        builder.AddNamedSystem("python_no_op", _no_op_system(plant.time_step()))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    cpu = time.process_time()
    simulator.AdvanceTo(float(times[-1]))
    return time.process_time() - cpu


def loop_bench(names=LOOP_SCENARIOS, *, log=print) -> dict:
    """``{loop: {scenario: {sim_time_s, completed, cpu_s_per_sim_s, realtime_factor_by_cpu,
    plant_only_cpu_s_per_sim_s, overhead_ratio, python_floor_cpu_s_per_sim_s,
    python_floor_ratio}}, overhead_ratio_median}``."""
    from sct_drake.scene.scenario import load_scenario

    results = {}
    for name in names:
        scenario = load_scenario(name)
        cpu, sim, times, positions, completed = closed_loop(scenario)
        plant_cpu = plant_only_cpu(scenario, times, positions)
        floor_cpu = plant_only_cpu(scenario, times, positions, python_no_op=True)
        results[name] = {
            "sim_time_s": round(sim, 3),
            "completed": completed,
            "cpu_s_per_sim_s": round(cpu / sim, 4),
            "realtime_factor_by_cpu": round(sim / cpu, 3),
            "plant_only_cpu_s_per_sim_s": round(plant_cpu / sim, 4),
            "overhead_ratio": round(cpu / plant_cpu, 2),
            "python_floor_cpu_s_per_sim_s": round(floor_cpu / sim, 4),
            "python_floor_ratio": round(floor_cpu / plant_cpu, 2),
        }
        row = results[name]
        log(
            f"  {name}: {row['cpu_s_per_sim_s']:.3f} CPU s per simulated s; the plant alone {row['plant_only_cpu_s_per_sim_s']:.3f}: x{row['overhead_ratio']:.1f}"
            f" (with one no-op Python system at its rate: x{row['python_floor_ratio']:.2f})"
        )
    ratios = [r["overhead_ratio"] for r in results.values()]
    return {"loop": results, "overhead_ratio_median": float(np.median(ratios)) if ratios else None}


#: Simulated seconds of :func:`host_reference`'s loop.
HOST_REFERENCE_S = 2.0


def host_reference(scenario) -> float:
    """This host's pace on the scenario's plant alone: the realtime factor by CPU of the
    plant-only loop (Drake's ``PidController`` holding the robot at its start) over
    :data:`HOST_REFERENCE_S`, what ``simulate`` prints beside its own factor."""
    cpu = plant_only_cpu(scenario, np.array([0.0, HOST_REFERENCE_S]), None)
    return HOST_REFERENCE_S / cpu if cpu > 0 else float("inf")
