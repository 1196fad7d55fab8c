"""One trial of the paper's evaluation (sec. VI-A, VI-B): a prediction and its ground truth.

A trial places the target, samples an activation pose, puts the arm there by IK, records the
prediction of steps A1-A2, and then, whatever the prediction, lets the Automaton drive the SCT in
the full dynamic simulation with contact (:func:`run_trial`). The ground-truth failure criteria of
Drawer-V and Mug and the Drawer-V sweep frame: docs/design-notes.md.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from sct_drake.errors import OptionError
from sct_drake.experiments.table1.metrics import at_rest_note
from sct_drake.planning.feasibility import kinematic_verdict
from sct_drake.planning.model import PlanningModel
from sct_drake.scene.joysticks import AutomatonJoystick, SimulatedUserJoystick
from sct_drake.scene.mismatch import Mismatch, nominal, world_scenario
from sct_drake.scene.scenario import Pose, load_scenario, replace

#: Simulated seconds a trial may take to complete its SCT.
TIME_LIMIT_S = 25.0
#: A trial short of its goal ends once everything has been at rest this long (simulated s;
#: ``run_simulation(end_at_rest_s=...)``): it would rest there until :data:`TIME_LIMIT_S`.
AT_REST_END_S = 1.0
#: IK attempts (fresh activation samples) before a trial gives up on a configuration.
MAX_IK_ATTEMPTS = 240
#: Sec. VI-A orientation tolerances around the mean (roll, pitch, yaw), rad.
DRAWER_V_RPY_RANGE = (0.4, 1.15, 1.5)
#: The Drawer-V grid in the sweep frame (m): bar positions.
DRAWER_V_X = (0.0, -0.15)
DRAWER_V_Y = (0.40, 0.60, 0.80, 1.00, 1.20)
DRAWER_V_Z = (-0.20, 0.10, 0.40, 0.70, 1.00)
#: Mug (sec. VI-B): activation position offsets (m) around the nominal activation pose.
MUG_OFFSETS = (
    (0.0, 0.0, 0.0),
    (-0.09, 0.0, 0.0),
    (0.0, -0.09, 0.0),
    (0.0, 0.09, 0.0),
    (0.0, 0.0, 0.09),
    (-0.09, -0.09, 0.0),
    (-0.09, 0.09, 0.0),
    (0.0, 0.0, -0.06),
    (-0.09, 0.0, 0.09),
    (0.06, 0.0, 0.06),
)
#: Mug: IK restarts from guesses around the start (normal spread, rad) where the first stalls.
MUG_IK_RESTARTS = 12
MUG_IK_RESTART_SPREAD_RAD = 0.3
#: Mug start configurations (sec. VI-B), both at the same activation pose: the scenario's
#: ("good": clear of everything but its own mount, manipulability 0.107) and one between a joint
#: limit and the virtual walls ("near_limit": the elbow, arm joint 4, 0.084 rad from its lower
#: limit, the upper arm 5 mm from the torso wall; manipulability 0.119, so it is the wall and the
#: limit that set it apart). It was found by a search over random IK seeds for configurations
#: within 4 cm of the walls and 0.3 rad of a limit. The IK of every near-limit trial starts from it
#: and is drawn toward it, as the arm driven from there to the activation pose would be.
MUG_NEAR_LIMIT_SEED = (-0.206, 1.045, 1.873, 1.207, -2.010, -0.088, 1.136, 0.499)
#: The starts of the mug sweep: the paper's protocol, "the robot was initialized on an initial
#: fixed seed configuration" (sec. VI-B), the near-limit one.
MUG_STARTS = ("near_limit",)
#: Who drives the ground truth's trial: the Automaton (the nearest-entry path that A1-A2 check) or
#: the simulated goal-directed user without impairment (``sct_drake.systems.users``).
DRIVERS = ("automaton", "user")
#: The scenario each experiment's specs are drawn in.
EXPERIMENT_SCENARIOS = {"drawer-v": "drawer_v", "mug": "mug_table"}


@dataclass(frozen=True)
class TrialSpec:
    experiment: str  # "drawer-v" or "mug"
    trial_id: str
    seed: int
    scenario: str
    object_xyz: tuple
    cell: tuple  # the grid cell, for heatmaps: (x, y, z) of the sweep frame / the activation offset
    start: str = ""  # mug: "good" or "near_limit"
    activation_offset: tuple = ()


def sweep_frame(model: PlanningModel) -> RigidTransform:
    """The Drawer-V sweep frame in the world (see docs/design-notes.md)."""
    handles = model.handles
    base = model.plant.GetFrameByName(handles.scenario.robot.base_frame, handles.robot)
    X_WB = base.CalcPoseInWorld(model.plant.CreateDefaultContext())
    R = RotationMatrix(np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))  # columns: x right, y forward, z up
    return RigidTransform(R, X_WB.translation())


def reachable_cells(scenario: str = "drawer_v", *, attempts: int = 8, seed: int = 0, progress=None) -> list[tuple]:
    """The grid cells where IK reliably puts the arm at a sampled activation pose (two probes of
    ``attempts`` samples both succeed); the others have no start configuration, so no trial.
    ``progress(done, total, what)`` is called after each cell."""
    model = PlanningModel(load_scenario(scenario))
    X_WF = sweep_frame(model)
    cells = []
    grid = [(x, y, z) for x in DRAWER_V_X for y in DRAWER_V_Y for z in DRAWER_V_Z]
    for done, cell in enumerate(grid, start=1):
        spec = TrialSpec("drawer-v", "probe", seed, scenario, tuple(X_WF @ np.array(cell)), cell)
        probe = PlanningModel(_scenario_for(spec))
        # Reachable when two independent probes both find a start configuration.
        found = [_draw_start(spec, probe, np.random.default_rng([seed, k]), attempts=attempts)[1] is not None for k in range(2)]
        if all(found):
            cells.append(cell)
        if progress is not None:
            progress(done, len(grid), "IK probes of the grid cells:")
    return cells


def drawer_v_specs(n_trials: int = 400, seed: int = 0, *, scenario: str = "drawer_v", progress=None) -> list[TrialSpec]:
    """The sec. VI-A grid (x at 0 and -0.15 m, a yz grid): trials spread evenly over the cells
    where the arm can be placed at an activation pose (:func:`reachable_cells`, which reports to
    ``progress``)."""
    model = PlanningModel(load_scenario(scenario))
    X_WF = sweep_frame(model)
    cells = reachable_cells(scenario, seed=seed, progress=progress)
    specs = []
    for k in range(int(n_trials)):
        cell = cells[k % len(cells)]
        repeat = k // len(cells)
        xyz = X_WF @ np.array(cell)
        specs.append(
            TrialSpec(
                "drawer-v",
                f"x{cell[0]:+.2f}_y{cell[1]:.2f}_z{cell[2]:.2f}_k{repeat}",
                int(seed) * 100_000 + k,
                scenario,
                tuple(float(v) for v in xyz),
                cell,
            )
        )
    return specs


def mug_offsets(n: int, seed: int = 0) -> list[tuple]:
    """``n`` activation position offsets (m) about the nominal activation pose, "varying EE
    positions (but not orientations)" (sec. VI-B): :data:`MUG_OFFSETS` first, then positions drawn
    uniformly in their bounding box (the same box on every robot: offsets of the EE, not of a
    joint), from ``seed``."""
    listed = [tuple(offset) for offset in MUG_OFFSETS[: int(n)]]
    box = np.array(MUG_OFFSETS)
    rng = np.random.default_rng([int(seed), len(MUG_OFFSETS)])
    drawn = [tuple(round(float(v), 3) for v in rng.uniform(box.min(axis=0), box.max(axis=0))) for _ in range(int(n) - len(listed))]
    return listed + drawn


def mug_specs(n_trials: int = 20, seed: int = 0, *, scenario: str = "mug_table", starts: tuple = MUG_STARTS) -> list[TrialSpec]:
    """Sec. VI-B: trials from the start configurations ``starts`` in turn (the paper's protocol,
    :data:`MUG_STARTS`: all from one fixed seed configuration, ``near_limit``; ``("good",
    "near_limit")`` pairs each position with the scenario's start as a control), each start at the
    activation positions of :func:`mug_offsets`, with a fixed orientation."""
    mug = load_scenario(scenario)
    unknown = [start for start in starts if start not in ("good", "near_limit")]
    if unknown or not starts:
        raise OptionError(f"mug starts must be 'good' or 'near_limit', got {list(starts)}")
    if "near_limit" in starts and len(mug.robot.arm_joints) != len(MUG_NEAR_LIMIT_SEED):
        raise OptionError(
            f"{mug.source}: the mug experiment's near-limit start (trial.MUG_NEAR_LIMIT_SEED, {len(MUG_NEAR_LIMIT_SEED)} joints) "
            f"was found for the EDAN-like arm; this robot has {len(mug.robot.arm_joints)} arm joints"
        )
    xyz = next(o.pose.xyz for o in mug.objects if o.object_class == "mug")
    offsets = mug_offsets(-(-int(n_trials) // len(starts)), seed)
    specs = []
    for k in range(int(n_trials)):
        start, position = starts[k % len(starts)], k // len(starts)
        offset = offsets[position]
        specs.append(TrialSpec("mug", f"{start}_{position:02d}", int(seed) * 100_000 + k, scenario, tuple(xyz), offset, start, offset))
    return specs


def reachable_mug_specs(
    n_trials: int = 20, seed: int = 0, *, scenario: str = "mug_table", starts: tuple = MUG_STARTS, max_candidates: int | None = None, progress=None
) -> list[TrialSpec]:
    """The first ``n_trials`` specs of :func:`mug_specs` whose activation position the arm is driven
    to from its start (sec. VI-B: the experimenter drives the EE there; a position the drive and
    the IK cannot reach from the seed configuration is passed over, as an experimenter would pick
    another). Each candidate is probed by the trial's own start draw (``_draw_start`` with the
    trial's random stream), so every spec kept gives a valid trial; the specs kept are those of
    ``mug_specs`` (ids, seeds, positions), in order. At most ``max_candidates`` (default ``2 *
    n_trials``) candidates are probed: fewer trials come back if too many are out of reach.
    ``progress(done, total, what)`` is called after each probe."""
    limit = int(max_candidates) if max_candidates is not None else 2 * int(n_trials)
    candidates = mug_specs(limit, seed, scenario=scenario, starts=starts)  # a prefix is mug_specs(n) itself
    kept = []
    for done, spec in enumerate(candidates, start=1):
        if len(kept) >= int(n_trials):
            break
        if _draw_start(spec, PlanningModel(_scenario_for(spec)), np.random.default_rng(spec.seed))[1] is not None:
            kept.append(spec)
        if progress is not None:
            progress(done, len(candidates), f"drives to the activation positions ({len(kept)} of {n_trials} reached):")
    return kept


def activation_pose(X_entry: RigidTransform, rpy: np.ndarray, *, pull_back_m: float = 0.0, approach: np.ndarray | None = None) -> RigidTransform:
    """An activation pose drawn around an entry pose: the orientation perturbed by ``rpy`` in the
    EE frame, the position pulled back by ``pull_back_m`` along ``approach`` (default: the EE's z)."""
    direction = X_entry.rotation().matrix()[:, 2] if approach is None else np.asarray(approach)
    R = X_entry.rotation() @ RotationMatrix(RollPitchYaw(np.asarray(rpy, dtype=float)))
    return RigidTransform(R, X_entry.translation() - pull_back_m * direction)


def _scenario_for(spec: TrialSpec, q_arm=None):
    scenario = load_scenario(spec.scenario)
    objects = [
        dataclasses.replace(o, pose=Pose(list(spec.object_xyz), list(o.pose.rpy_deg))) if o.object_class in ("drawer_vertical", "mug") else o
        for o in scenario.objects
    ]
    # The experiment chooses its own starts and judges collisions by its ground truth.
    scenario = replace(scenario, objects=objects, allow_start_in_collision=True)
    if q_arm is not None:
        scenario = replace(scenario, robot=dataclasses.replace(scenario.robot, start_configuration=[float(v) for v in q_arm]))
    return scenario


def _draw_start(spec: TrialSpec, model: PlanningModel, rng: np.random.Generator, *, attempts: int = MAX_IK_ATTEMPTS):
    """(activation pose, arm configuration) by the experiment's rule, or (None, None)."""
    from sct_drake.planning.ik import solve_ik

    task = next(iter(model.tasks().values()))
    q_default = model.plant.GetDefaultPositions()
    q_seed = q_default[model.handles.arm_position_indices].copy()
    if spec.experiment == "mug":
        from sct_drake.planning.connect import Connector

        plant_context = model.plant.CreateDefaultContext()
        X_nominal = model.handles.end_effector_frame.CalcPoseInWorld(plant_context)
        if spec.start == "near_limit":
            q_seed = np.array(MUG_NEAR_LIMIT_SEED)
        X = RigidTransform(X_nominal.rotation(), X_nominal.translation() + np.array(spec.activation_offset))
        # The arm as if driven there from the start (sec. VI-B: the experimenter drives the EE from
        # the seed configuration to the activation pose): the connect step's joint path from the
        # start, then the IK polishes the pose, drawn toward where the drive ended.
        q_full = q_default.copy()
        q_full[model.handles.arm_position_indices] = q_seed
        connector = Connector(model)
        connector.set_configuration(q_full)
        connector.set_posture(q_seed)
        drive = connector.connect(connector.end_effector_pose(), X, q_seed)
        q_driven = drive.q_end if drive.success else q_seed
        # Restarts from guesses around it where the solver stalls in a local minimum.
        for attempt in range(MUG_IK_RESTARTS + 1):
            guess = q_driven if attempt == 0 else q_driven + rng.normal(0.0, MUG_IK_RESTART_SPREAD_RAD, len(q_driven))
            model.set_positions(q_default)
            q = solve_ik(model, X, q_driven, collision_free=True, initial_guess=guess)
            if q is not None:
                return X, q
        return None, None
    for _ in range(attempts):
        b = task.tsr.sample(rng)  # EE position uniform in the first offset's bounds
        X = activation_pose(task.tsr.poses(b)[0], rng.uniform(-np.array(DRAWER_V_RPY_RANGE), DRAWER_V_RPY_RANGE))
        model.set_positions(q_default)
        q = solve_ik(model, X, q_seed, collision_free=True)
        if q is not None:
            return X, q
    return None, None


def _pose_string(X: RigidTransform) -> str:
    return json.dumps({"xyz": np.round(X.translation(), 5).tolist(), "rpy": np.round(RollPitchYaw(X.rotation()).vector(), 5).tolist()})


def ground_truth_scenario(scenario, mismatch: Mismatch | None, seed: int, driver: str, task_id: str):
    """The scenario the ground truth simulates: ``mismatch`` (its draws from the trial's ``seed``)
    in the world, driven by ``driver`` (:data:`DRIVERS`) on ``task_id``."""
    if driver not in DRIVERS:
        raise OptionError(f"--driver must be one of {', '.join(DRIVERS)}, got '{driver}'")
    joystick = AutomatonJoystick(task=task_id) if driver == "automaton" else SimulatedUserJoystick(impairment="none", seed=int(seed), task=task_id)
    block = dataclasses.replace(mismatch or Mismatch(), seed=int(seed))
    return replace(scenario, joystick=joystick, mismatch=block)


def run_trial(spec: TrialSpec, mismatch: Mismatch | None = None, driver: str = "automaton") -> dict:
    """Runs one trial and returns its CSV row (see docs/design-notes.md for ground truth).

    ``mismatch``: the simulated world's (``sct_drake.scene.mismatch``), drawn from the trial's seed
    (the row's ``mismatch_seed``); the prediction is made on the scenario's model all the same. The
    task of the ground truth is placed where the world has the object (a pose error is the
    predictor's perception error). ``driver``: who drives the ground truth (:data:`DRIVERS`). The
    row has both verdicts: ``predicted_fail`` (the layered predictor) and
    ``kinematic_predicted_fail`` (the kinematic layer alone, read from the same check)."""
    from sct_drake.apps.simulation import RunOptions, run_simulation

    started = time.perf_counter()
    rng = np.random.default_rng(spec.seed)
    model = PlanningModel(_scenario_for(spec))
    X_activation, q_arm = _draw_start(spec, model, rng)
    row = {
        "trial_id": spec.trial_id,
        "experiment": spec.experiment,
        "seed": spec.seed,
        "scenario": spec.scenario,
        "cell_x": spec.cell[0],
        "cell_y": spec.cell[1],
        "cell_z": spec.cell[2],
        "start": spec.start,
        "object_xyz": json.dumps([round(v, 5) for v in spec.object_xyz]),
        "mismatch": (mismatch or Mismatch()).level,
        "mismatch_seed": spec.seed,
        "driver": driver,
    }
    if q_arm is None:
        row.update(
            valid=False,
            predicted_fail=True,
            kinematic_predicted_fail=True,
            prediction_step="",
            decided_by="",
            prediction_reason="no IK solution for the activation pose",
            failed=True,
            ground_truth_reason="no start configuration",
            activation_pose="",
            start_configuration="",
            time_prediction_s=0.0,
            time_simulation_s=0.0,
            sim_time_s=0.0,
            states="",
            wall_time_s=time.perf_counter() - started,
            mismatch_drawn="",
        )
        return row
    scenario = _scenario_for(spec, q_arm)
    from sct_drake.planning import PlanningSubsystem

    planner = PlanningSubsystem(scenario)
    task_id = planner.default_task()
    q_full = planner.model.plant.GetDefaultPositions()
    t = time.perf_counter()
    prediction = planner.plan(task_id, q_full, refine_region=False)  # steps A1-A2 only
    time_prediction = time.perf_counter() - t
    mug = spec.experiment == "mug"
    watch = RunOptions(
        name=spec.scenario,
        activation="always",
        time_limit=TIME_LIMIT_S,
        check_interval=0.05,
        stop_on_collision=True,
        ignore_self_collision=mug,
        end_at_rest_s=AT_REST_END_S,
    )
    truth = ground_truth_scenario(scenario, mismatch, spec.seed, driver, task_id)
    world = world_scenario(truth)
    # The ground truth's SCT on the objects where the world has them (the prediction's stay nominal).
    truth_planner = planner if world is truth else PlanningSubsystem(nominal(world))
    report = run_simulation(truth, watch, planner=truth_planner)
    details = report.details
    collision = details.get("collision")
    # Mug (sec. VI-B): "regardless of any minor self-collision" (not watched); touching the virtual
    # walls or the scene (the hand on the mug aside) stops the real robot, as in Drawer-V.
    if collision is not None:
        failed, reason = True, f"collision: {', '.join(collision['pairs'])}"
    elif mug:  # grasped and lifted
        failed = not report.success
        reason = "" if report.success else "not lifted" if details.get("completed") else _stuck(details)
    else:
        failed = not details.get("completed")
        rested = "" if details.get("at_rest_s") is None else at_rest_note(details["at_rest_s"])
        reason = "" if details.get("completed") else f"unreachable: {_stuck(details)} within {TIME_LIMIT_S:.0f} s{rested}"
    f = prediction.feasibility
    row.update(
        valid=True,
        predicted_fail=not f.feasible,
        kinematic_predicted_fail=not kinematic_verdict(f),
        prediction_step=f.failed_step or "",
        decided_by=f.decided_by,
        prediction_reason="" if f.reason is None else f"{f.reason.kind}: {f.reason.detail} [{', '.join(f.reason.bodies)}]",
        failed=bool(failed),
        ground_truth_reason=reason,
        activation_pose=_pose_string(X_activation),
        start_configuration=json.dumps(np.round(q_arm, 5).tolist()),
        time_prediction_s=time_prediction,
        time_simulation_s=report.wall_time_s,
        sim_time_s=report.sim_time_s,
        states=" > ".join(report.states),
        wall_time_s=time.perf_counter() - started,
        mismatch_drawn=json.dumps(details["mismatch"]) if "mismatch" in details else "",
    )
    return row


def _stuck(details: dict) -> str:
    """Where a ground-truth run that did not complete stopped: the SCT state it stayed in, or, where
    no SCT became active (the arm held short of the activation distance, e.g. by the walls guard),
    that."""
    state = details.get("stuck_in")
    return f"no transition from {state}" if state else "never activated (held in default mode)"
