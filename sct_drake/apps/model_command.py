"""``sct-drake model``: the model summary of a scenario (DOFs, joint limits, objects) and a short
hold of its start posture."""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from sct_drake.apps import arguments
from sct_drake.scene.scenario import DEFAULT_SCENARIO, load_scenario


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO, help="scenario name or file (default: %(default)s)")
    parser.add_argument("--duration", type=arguments.positive_seconds, default=2.0, help="simulated seconds (default: %(default)s)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.set_defaults(run=run)
    return parser


def model_summary(handles) -> dict:
    """DOFs, joint limits and objects of a built scene."""
    plant = handles.plant
    lower, upper = handles.arm_position_limits()
    arm = []
    for joint, lo, hi, vel, effort in zip(handles.arm_joints, lower, upper, handles.arm_velocity_limits(), handles.arm_effort_limits()):
        # A continuous joint's limits are null (JSON has no infinity).
        arm.append(
            {
                "joint": joint.name(),
                "lower_rad": float(lo) if np.isfinite(lo) else None,
                "upper_rad": float(hi) if np.isfinite(hi) else None,
                "velocity_rad_s": float(vel),
                "effort_nm": float(effort),
            }
        )
    return {
        "robot_dofs": len(handles.arm_joints),
        "hand_dofs": len(handles.hand_joints),
        "passive_joints": [joint.name() for joint in handles.passive_joints],  # no actuator, no command
        "plant_positions": plant.num_positions(),
        "arm_joints": arm,
        "objects": [{"id": o.id, "class": o.object_class, "xyz": list(o.pose.xyz), "fixed": o.fixed} for o in handles.scenario.objects],
        "virtual_walls": handles.virtual_walls is not None,
    }


def run(args) -> int:
    from pydrake.systems.analysis import Simulator

    from sct_drake.planning.ik import resolve_start_pose
    from sct_drake.planning.model import PlanningModel
    from sct_drake.station.diagram import make_posture_hold_diagram

    scenario = resolve_start_pose(load_scenario(args.scenario))  # a start_pose: the configuration it is solved into
    PlanningModel(scenario).check_start()  # a start in collision is refused, not held
    built = make_posture_hold_diagram(scenario)
    handles = built.handles
    simulator = Simulator(built.diagram)
    plant_context = handles.plant.GetMyContextFromRoot(simulator.get_context())
    X_start = handles.end_effector_frame.CalcPoseInWorld(plant_context)
    wall = time.perf_counter()
    simulator.AdvanceTo(args.duration)
    wall = time.perf_counter() - wall
    drift = float(np.linalg.norm(handles.end_effector_frame.CalcPoseInWorld(plant_context).translation() - X_start.translation()))
    summary = model_summary(handles)
    summary.update({"scenario": args.scenario, "sim_time_s": args.duration, "wall_time_s": wall, "end_effector_drift_m": drift})
    if args.json:
        print(json.dumps(summary))
        return 0
    print(
        f"scenario {args.scenario}: {summary['robot_dofs']}-DOF arm, {summary['hand_dofs']} finger joints, {summary['plant_positions']} plant positions"
    )
    print("arm joint limits (deg):")
    for joint in summary["arm_joints"]:
        limits = (
            "   continuous   "
            if joint["lower_rad"] is None or joint["upper_rad"] is None
            else f"[{np.degrees(joint['lower_rad']):7.1f}, {np.degrees(joint['upper_rad']):6.1f}]"
        )
        print(f"  {joint['joint']:<16} {limits}  {joint['velocity_rad_s']:.1f} rad/s  {joint['effort_nm']:.0f} Nm")
    if summary["passive_joints"]:
        print("passive joints (in neither robot.arm_joints nor robot.hand_joints: no torque): " + ", ".join(summary["passive_joints"]))
    print("objects: " + ", ".join(f"{o['id']} ({o['class']})" for o in summary["objects"]))
    print(f"virtual walls: {'on' if summary['virtual_walls'] else 'off'}")
    print(f"held the start posture for {args.duration:.1f} s: end-effector drift {drift * 1000:.2f} mm")
    return 0
