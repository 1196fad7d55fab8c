"""``sct-drake setup``: a vendor's model read into a ``robot:`` block (or, with ``--scene``, a whole
scenario: that scene with its robot replaced), written with comments and loaded back to check it."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from sct_drake.apps import arguments
from sct_drake.apps.output import log
from sct_drake.errors import OptionError


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("model", nargs="?", help="the arm-and-hand URDF or SDF (a path or a package:// URI)")
    parser.add_argument(
        "--check",
        type=arguments.nonempty,
        metavar="FILE.yaml",
        help="only the readiness table and the grasp self-test of a scenario (exit 0 when ready, 1 when not)",
    )
    parser.add_argument(
        "--packages", nargs="+", default=[], metavar="NAME=DIR", help="packages the model refers to (package://NAME/...), each NAME=DIR"
    )
    parser.add_argument(
        "--arm",
        type=arguments.nonempty,
        metavar="JOINT",
        help="a whole robot's arm to take: its first joint (the model is cut at the link it hangs from)",
    )
    parser.add_argument("--scene", type=arguments.nonempty, metavar="SCENARIO", help="write that scene's whole scenario with this robot in it")
    parser.add_argument(
        "--srdf",
        type=arguments.nonempty,
        metavar="FILE.srdf",
        help="the vendor's SRDF whose disabled collision pairs become filters (default: ../srdf/ beside a URDF)",
    )
    parser.add_argument(
        "--fit-reach", action="store_true", help="with --scene: move the scene's furniture and objects toward the arm until its task is within reach"
    )
    parser.add_argument("--out", type=arguments.output_file, metavar="FILE.yaml", help="where to write the block (or the scenario)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.set_defaults(run=run)
    return parser


def _packages(items: list[str]) -> dict[str, Path]:
    packages = {}
    for item in items:
        name, sep, directory = item.partition("=")
        if not sep or not name or not directory:
            raise OptionError(f"--packages {item}: expected NAME=DIR")
        if not Path(directory).is_dir():
            raise OptionError(f"--packages {item}: not a directory: {directory}")
        packages[name] = Path(directory).resolve()
    return packages


def _relative(path: Path, out: Path) -> str:
    try:
        return os.path.relpath(path.resolve(), out.resolve().parent)
    except ValueError:  # another drive
        return str(path.resolve())


def robot_yaml(block: dict, notes: dict, *, header: str) -> str:
    """The ``robot:`` block as YAML text (flow-style values), each derived field with its comment."""
    lines = [f"# {line}" for line in header.splitlines()] + ["robot:"]
    for key, value in block.items():
        if key in notes:
            lines.append(f"  # {notes[key]}")
        lines.append(f"  {key}: {json.dumps(value)}")
    return "\n".join(lines) + "\n"


def _replace_robot(scene_text: str, robot_text: str) -> str:
    """``scene_text`` with its top-level ``robot:`` block (and the comments just above it) replaced."""
    lines = scene_text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("robot:"))
    end = next((i for i in range(start + 1, len(lines)) if lines[i] and not lines[i].startswith((" ", "#"))), len(lines))
    return "\n".join(lines[:start] + robot_text.rstrip("\n").splitlines() + lines[end:]) + "\n"


#: IK solutions of the start pose tried for a start the task is feasible from.
START_CANDIDATES = 12
#: A start with a joint nearer its limit than this (rad or m) is tried after those without.
START_LIMIT_MARGIN = 0.1


def feasible_start(scenario):
    """``(arm configuration or None, verdict in words, the reason's kind or None)``: of the IK
    solutions of the scenario's ``start_pose`` (the joints' centres, then seeded random
    configurations), the first from which its task passes A1-A2."""
    import numpy as np

    from sct_drake.planning import PlanningSubsystem
    from sct_drake.planning.arm_reach import joint_box
    from sct_drake.planning.ik import resolve_start_pose, solve_ik

    resolved = resolve_start_pose(scenario)
    planner = PlanningSubsystem(resolved)
    model = planner.model
    task = planner.default_task()
    arm = model.handles.arm_position_indices
    q_default = model.plant.GetPositions(model.plant_context).copy()
    X = scenario.robot.start_pose.to_rigid_transform()
    lower, upper = joint_box(model.handles)
    rng = np.random.default_rng(0)
    candidates = [np.array(resolved.robot.start_configuration)] + [rng.uniform(lower, upper) for _ in range(START_CANDIDATES - 1)]

    def solutions():
        """The IK solutions in the order they are tried: each with every joint clear of its limits
        as it is solved, the others after them all (a joint at its limit at the start leaves the
        controller no room there: Talos's wrist at its stop stalled the lift short of its goal)."""
        near = []
        for index, seed in enumerate(candidates):
            q = seed if index == 0 else solve_ik(model, X, seed, collision_free=True)
            if q is not None and float(np.min(np.minimum(q - lower, upper - q))) < START_LIMIT_MARGIN:
                near.append((index, q))
            elif q is not None:
                yield index, q
        yield from near

    first = None
    for index, q in solutions():
        q_full = q_default.copy()
        q_full[arm] = q
        result = planner.plan(task, q_full, refine_region=False)
        if result.feasible:  # written to 6 decimals, kept inside the limits that rounding could cross
            return np.clip(np.round(q, 6), lower + 1e-6, upper - 1e-6), f"feasible (IK solution {index + 1} of {len(candidates)})", None
        first = first or result
    reason = first.to_json()["reason"] if first is not None else None
    return None, "infeasible from every IK solution" + (f": {reason['kind']}: {reason['detail']}" if reason else ""), reason and reason["kind"]


#: Where a scene's start pose is out of the arm's reach, it is drawn back toward the mount: these
#: fractions of the way from the mount.
BACK_OFF_FRACTIONS = (1.0, 0.9, 0.8, 0.7, 0.6, 0.5)


def find_start(scenario, *, X_mount):
    """``(configuration or None, verdict, start_pose or None, the reason's kind or None)``: the scene's start pose, or where
    no collision-free IK reaches it, the same orientation drawn back toward the mount
    (:data:`BACK_OFF_FRACTIONS`); of each pose's IK solutions the first from which the task is
    feasible (:func:`feasible_start`). Without one, the first pose that solves (``start_pose``)."""
    import dataclasses

    import numpy as np

    from sct_drake.geometry.poses import Pose
    from sct_drake.planning.ik import resolve_start_pose
    from sct_drake.scene.scenario import ScenarioError, replace

    start = scenario.robot.start_pose
    solved = None
    verdict = "no collision-free IK of the start pose, nor of it drawn back toward the mount"
    kind = None
    for fraction in BACK_OFF_FRACTIONS:
        xyz = np.asarray(X_mount) + fraction * (np.asarray(start.xyz) - np.asarray(X_mount))
        pose = Pose(xyz=[round(float(v), 4) for v in xyz], rpy_deg=list(start.rpy_deg))
        candidate = replace(scenario, robot=dataclasses.replace(scenario.robot, start_pose=pose))
        try:
            resolve_start_pose(candidate)
        except ScenarioError:
            continue
        if solved is None:
            solved = {"xyz": pose.xyz, "rpy_deg": pose.rpy_deg}
        chosen, verdict, kind = feasible_start(candidate)
        if chosen is not None:
            return (
                chosen,
                verdict + ("" if fraction == 1.0 else f", the start pose drawn back to {fraction:.0%} of its distance from the mount"),
                None,
                None,
            )
    return None, verdict, solved, kind


def _add_srdf_filters(derived, srdf) -> None:
    """The vendor's SRDF's disabled pairs (MoveIt's self-collision matrix, from the real meshes)
    added to the sampled collision filters: Drake collides a mesh's convex hull, so links whose
    meshes never meet can touch in Drake (Talos's forearm and wrist sensor)."""
    from sct_drake.scene.vendor_urdf import srdf_disabled_pairs

    if srdf is None:
        return
    sampled = derived.block.get("collision_filters", [])
    vendor = srdf_disabled_pairs(srdf, derived.links)
    merged = sorted({tuple(pair) for pair in sampled} | {tuple(pair) for pair in vendor})
    if len(merged) > len(sampled):
        derived.block["collision_filters"] = [list(pair) for pair in merged]
        own = f"the {len(vendor)} pairs of the arm that the vendor's {Path(srdf).name} disables"
        derived.notes["collision_filters"] = derived.notes["collision_filters"] + "; and " + own if "collision_filters" in derived.notes else own


def fit_reach(scene, scene_text: str, block: dict, notes: dict, *, header: str, out: Path, X_mount):
    """``setup --fit-reach``: the scene's objects (and the start pose with them) moved toward the
    arm in steps until its task is no longer out of reach (or the most is moved); writes each try
    to ``out``. Returns ``(scene text, configuration, verdict, start_pose, shift in m)``."""
    from sct_drake.apps.setup_mount import MOST_SHIFT_M, SHIFT_STEP_M, shifted_scene_text, toward_arm
    from sct_drake.scene.scenario import load_scenario

    direction = toward_arm(scene, X_mount)
    start = list(block["start_pose"]["xyz"])
    shift, kind, text = 0.0, "unreachable", scene_text
    chosen = verdict = pose = None
    while kind == "unreachable" and shift < MOST_SHIFT_M - 1e-9 and direction.any():
        shift = round(shift + SHIFT_STEP_M, 4)
        text = shifted_scene_text(scene_text, shift * direction)
        block["start_pose"]["xyz"] = [round(start[0] + shift * direction[0], 4), round(start[1] + shift * direction[1], 4), start[2]]
        notes["start_pose"] = f"the scene's own robot starts its hand here, moved {shift:.2f} m with the scene (--fit-reach)"
        out.write_text(_replace_robot(text, robot_yaml(block, notes, header=header)))
        chosen, verdict, pose, kind = find_start(load_scenario(str(out)), X_mount=X_mount)
    text = f"# The scene's furniture and objects moved {shift:.2f} m toward the arm, within its reach (sct-drake setup --fit-reach).\n" + text
    return text, chosen, verdict + f"; the scene moved {shift:.2f} m toward the arm", pose, shift


def _print_readiness(rows, *, to_json: bool, result: dict) -> bool:
    ready = all(ok for _, ok, _ in rows)
    result["readiness"] = [{"check": name, "ok": ok, "found": found} for name, ok, found in rows]
    result["ready"] = ready
    if not to_json:
        width = max(len(name) for name, _, _ in rows)
        for name, ok, found in rows:
            print(f"{name:<{width}}  {'ok ' if ok else 'NO '} {found}")
        print("ready" if ready else "not ready: see the rows marked NO")
        grasps = [(name.split(": ", 1)[1], ok) for name, ok, _ in rows if name.startswith("grasp: ")]
        basics = all(ok for name, ok, _ in rows if not name.startswith("grasp: "))
        if grasps and basics and not ready:
            usable = [name for name, ok in grasps if ok]
            print(f"ready for: {', '.join(usable) or 'no grasping task'}; not for: {', '.join(name for name, ok in grasps if not ok)}")
    result["ready_for"] = (
        [name.split(": ", 1)[1] for name, ok, _ in rows if name.startswith("grasp: ") and ok]
        if all(ok for name, ok, _ in rows if not name.startswith("grasp: "))
        else []
    )
    return ready


def run(args) -> int:
    import numpy as np
    from pydrake.math import RollPitchYaw

    from sct_drake.apps.setup_check import readiness
    from sct_drake.planning.ik import resolve_start_pose
    from sct_drake.scene.paths import split_package_uri
    from sct_drake.scene.plant import make_control_plant
    from sct_drake.scene.robot_setup import derive_robot
    from sct_drake.scene.scenario import load_scenario
    from sct_drake.scene.vendor_urdf import vendor_srdf

    if args.check:
        if args.model or args.out or args.scene:
            raise OptionError("--check FILE.yaml takes no model, --out or --scene")
        result = {"checked_file": args.check}
        ready = _print_readiness(readiness(load_scenario(args.check)), to_json=args.json, result=result)
        if args.json:
            print(json.dumps(result))
        return 0 if ready else 1
    if not args.model or not args.out:
        raise OptionError("setup needs a MODEL and --out FILE.yaml (or --check FILE.yaml)")
    out = Path(args.out)
    packages = _packages(args.packages)
    model_path = Path(args.model)
    model = args.model if split_package_uri(args.model) is not None else str(model_path.resolve())
    if split_package_uri(args.model) is None and not model_path.is_file():
        raise OptionError(f"{args.model}: model file not found")
    derived = derive_robot(model, packages=packages, source=args.model, arm=args.arm)
    _add_srdf_filters(derived, args.srdf or (None if split_package_uri(args.model) is not None else vendor_srdf(model_path)))
    block = dict(derived.block)
    if split_package_uri(args.model) is None:
        block["model"] = _relative(model_path, out)
    if packages:
        block = {"model": block["model"], "packages": {name: _relative(path, out) for name, path in packages.items()}, **block}
    header = f"Derived by sct-drake setup from {args.model}: check it with sct-drake check / simulate."
    text = None
    if args.scene:
        scene = load_scenario(args.scene)
        control = make_control_plant(resolve_start_pose(scene))
        scene_context = control.plant.CreateDefaultContext()
        X = control.end_effector_frame.CalcPoseInWorld(scene_context)
        mount = control.plant.GetFrameByName(scene.robot.base_frame).CalcPoseInWorld(scene_context).translation()
        block["mount_frame"] = scene.robot.mount_frame
        block["mount_pose"] = {"xyz": list(scene.robot.mount_pose.xyz), "rpy_deg": list(scene.robot.mount_pose.rpy_deg)}
        if derived.shoulder_in_base is not None:  # an arm cut out of a whole robot: its shoulder where the scene's arm is mounted
            R = scene.robot.mount_pose.to_rigid_transform().rotation().matrix()
            block["mount_pose"]["xyz"] = [
                round(float(v), 4) for v in np.asarray(scene.robot.mount_pose.xyz) - R @ np.asarray(derived.shoulder_in_base)
            ]
            derived.notes["mount_pose"] = "the arm's first joint where the scene's own arm is mounted (the rest of the robot is cut away)"
        block.pop("start_configuration", None)
        rpy = [round(float(v), 2) for v in RollPitchYaw(X.rotation()).vector() * 180 / 3.141592653589793]
        block["start_pose"] = {"xyz": [round(float(v), 4) for v in X.translation()], "rpy_deg": rpy}
        derived.notes["start_pose"] = f"the scene's own robot starts its hand here ({Path(scene.source).name}); solved by IK at load"
        robot_text = robot_yaml(block, derived.notes, header=header)
        scene_text = Path(scene.source).read_text()
        text = _replace_robot(scene_text, robot_text)
    else:  # the block alone, loadable on its own: the robot on the world, no walls
        text = (
            robot_yaml(block, derived.notes, header=header)
            + "# No scene: the robot alone (sct-drake setup --scene S writes S with this robot in it).\nvirtual_walls: false\n"
        )
    out.write_text(text)
    if args.scene and derived.shoulder_in_base is not None:  # a wide shoulder clear of the mount's body, not its plane only
        from sct_drake.apps.setup_mount import shoulder_lift_clear_of_mount

        lift = shoulder_lift_clear_of_mount(load_scenario(str(out)))
        if lift > 0.0:
            block["mount_pose"]["xyz"][2] = round(block["mount_pose"]["xyz"][2] + lift, 4)
            derived.notes["mount_pose"] += f", raised {lift:.3f} m more for the first link to clear {scene.robot.mount_frame.partition('::')[0]}"
            out.write_text(_replace_robot(scene_text, robot_yaml(block, derived.notes, header=header)))
    log(f"setup: wrote {out}")
    for line in derived.diagnostics:
        log(f"  note: {line}")
    result = {"out": str(out), "robot": block, "diagnostics": derived.diagnostics, "checked": None}
    if args.scene:  # the written scenario loads; a start the scene's task is feasible from
        try:
            chosen, verdict, pose, kind = find_start(load_scenario(str(out)), X_mount=mount)
            if args.fit_reach and chosen is None and kind == "unreachable":
                scene_text, chosen, verdict, pose, shift = fit_reach(scene, scene_text, block, derived.notes, header=header, out=out, X_mount=mount)
                result["scene_moved_m"] = shift
            elif kind == "unreachable":
                verdict += " (--fit-reach moves the scene within this arm's reach)"
            if pose is not None:
                block["start_pose"] = pose
            if chosen is not None:
                block.pop("start_pose")
                block["start_configuration"] = [float(v) for v in chosen]
                derived.notes["start_configuration"] = (
                    f"an IK solution of the hand pose {Path(scene.source).name}'s own robot starts at (drawn back toward the mount "
                    "where this arm cannot reach it), from which the scene's task is feasible (A1-A2)"
                )
            out.write_text(_replace_robot(scene_text, robot_yaml(block, derived.notes, header=header)))
            load_scenario(str(out))
            result["checked"] = {
                "loads": True,
                "start": "solved, collision-free" if chosen is not None or pose is not None else "none",
                "task": verdict,
            }
            log(f"  the scenario loads; the task from its start: {verdict}")
        except Exception as error:  # a user's model: say what failed, keep the file for editing
            message = " ".join(str(error).split())
            result["checked"] = {"loads": False, "error": message}
            log(f"  the written scenario does not run as it is: {message}")
    try:  # the self-test of what was written
        _print_readiness(readiness(load_scenario(str(out))), to_json=args.json, result=result)
    except Exception as error:  # the file stays for editing; say why it cannot be tested
        result["readiness"], result["ready"] = None, False
        log(f"  no self-test: {' '.join(str(error).split())}")
    if args.json:
        print(json.dumps(result))
    return 0
