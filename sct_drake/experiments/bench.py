"""``sct-drake bench``: the computation-time benchmark of the paper (sec. VI-C, Table II).

For each task (Mug on ``mug_table``, Container on ``container_shelf``, Drawer-H on
``drawer_h_side``, whose cabinet far to the right adds the kinematic limitations the paper added on
purpose) start configurations are drawn as in sec. VI-C and the planner (:meth:`PlanningSubsystem.plan`)
is run from each, until N infeasible and N feasible trials are collected (N = ``--trials``) or
``MAX_DRAWS_PER_TRIAL * N`` draws are spent (the cell is then reported short).

A draw (:meth:`TaskBench.draw`):

* position: ``b`` uniform in the template bounds, the position of its entry pose ``poses(b)[0]``
  (the TSR's first offset), then pulled back along the approach axis (the unit vector from the
  entry to the pre-grasp via point of the same ``b``) by a uniform 0.02-0.12 m, so the hand starts
  before the entry and A1 has a path to check (on the entry itself A1 would be a single waypoint);
* orientation: the entry pose's orientation perturbed by a uniform roll/pitch/yaw within the
  paper's ranges (Mug & Container r +-0.8, p +-0.2, y +-0.3 rad; Drawer-H r +-0.3, p +-1.58,
  y +-0.3 rad), applied in the EE frame: ``R_WE = R_W,entry * RollPitchYaw(r, p, y)`` (Drake's
  RPY, ``Rz(y) Ry(p) Rx(r)``). With the EE convention of the templates (z the approach, x the
  fingers' closing direction) roll tilts the approach about the closing direction, pitch turns
  it about the EE y axis (for Drawer-H: about the handle bar, i.e. grasping the bar from above or
  below) and yaw turns the hand about the approach axis;
* the configuration by global IK, ``solve_ik(model, X_WE, q_seed=<the scenario's start arm
  configuration>, collision_free=False)``; draws where IK fails are skipped (and counted). The rest
  of the plant (hand open, objects) stays at the scenario's defaults.

The random stream of a task is ``np.random.default_rng([seed, k])`` with ``k`` the task's fixed
index in :data:`TASKS`, and every draw consumes the same numbers whatever its outcome, so the
draws of a task do not depend on the other tasks run or on the planner's results.

Measured steps (per task; cells hold ``mean_s``, ``std_s`` (sample std), ``median_s``, ``n``, and
``min_s``, ``max_s``, ``target_n``, ``short``). Once a task's feasible cell is full, further draws
are only classified by A1-A2 (B3-B5 would be thrown away):

* ``A1-A2 (infeasible)``: ``timing_s['feasibility']`` of the infeasible trials (also: counts by
  failed step and reason kind, ``start_invalid``, the starts that IK put in collision or at a
  singularity, which fail A1 at once, and ``valid_start_median_s``, the median of the others);
* ``A1-B4 (feasible)``: ``feasibility + refinement`` of the feasible trials;
* ``B5 (feasible)``: ``timing_s['instantiation']`` of the feasible trials.

Where the time goes (issue 17 item 4): the infeasible cell's ``phases`` and the feasible cell's
``phases``, ``a1_a2_phases`` and ``b3_b4_phases`` hold, per phase (``ik``, ``collision``,
``rollout``, ``map``, ``other``), the median seconds per trial and the share of the step's time
(:func:`~sct_drake.experiments.bench_table.phase_cell`); the text output prints them as a table.

Baseline: the same A1 + A2 EE paths of every trial are connected by our connect step and by a
connect built from Drake's stock parts, both timed (:mod:`sct_drake.experiments.baseline`, which
says what is the same and what differs).

JSON (``--json``): ``{task: {step: cell}}`` for the tasks run, plus ``baseline`` (``per_task.<task>``:
``ratio_median``, ``agreement`` and the rest of :func:`~sct_drake.experiments.baseline.baseline_summary`;
``ratio_median``, the median over the tasks),
``draws`` (per task: draws, IK failures, infeasible by failed step and reason kind, and so on) and
``settings``.
"""

from __future__ import annotations

import dataclasses

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform

from sct_drake.experiments.baseline import (
    DrakeBaselineConnector,
    baseline_report,
    compare_baseline,
)
from sct_drake.experiments.bench_table import format_table, phase_cell, step_phases
from sct_drake.experiments.statistics import counts, median, summarize
from sct_drake.experiments.trial import activation_pose
from sct_drake.planning import PlanningSubsystem, RefinementSettings
from sct_drake.planning.feasibility import allowed_contacts, check_feasibility
from sct_drake.planning.ik import solve_ik
from sct_drake.scenario import Scenario, ScenarioError, load_scenario

STEP_INFEASIBLE = "A1-A2 (infeasible)"
STEP_FEASIBLE = "A1-B4 (feasible)"
STEP_INSTANTIATION = "B5 (feasible)"
STEPS = (STEP_INFEASIBLE, STEP_FEASIBLE, STEP_INSTANTIATION)

#: The EE is pulled back before the entry by a uniform distance in this range (m).
PULL_BACK_M = (0.02, 0.12)
#: At most this many draws per requested trial (per task).
MAX_DRAWS_PER_TRIAL = 40
DEFAULT_TRIALS = 20


@dataclass(frozen=True)
class BenchTaskSpec:
    key: str  # the task template's name, the key in the results
    label: str  # the column of Table II
    scenario: str
    rpy_range: tuple[float, float, float]  # +- roll, pitch, yaw (rad), EE frame


#: The tasks of Table II, in the paper's column order (the order fixes the random streams).
TASKS: dict[str, BenchTaskSpec] = {
    "mug": BenchTaskSpec("mug", "Mug", "mug_table", (0.8, 0.2, 0.3)),
    "container": BenchTaskSpec("container", "Container", "container_shelf", (0.8, 0.2, 0.3)),
    "drawer_h": BenchTaskSpec("drawer_h", "Drawer-H", "drawer_h_side", (0.3, 1.58, 0.3)),
}

#: Table II of the paper: (mean, std) in seconds over 20 trials.
PAPER_TABLE_II = {
    "mug": {STEP_INFEASIBLE: (0.43, 0.16), STEP_FEASIBLE: (1.55, 0.40), STEP_INSTANTIATION: (0.07, 0.03)},
    "container": {STEP_INFEASIBLE: (0.63, 0.45), STEP_FEASIBLE: (2.86, 1.04), STEP_INSTANTIATION: (0.07, 0.04)},
    "drawer_h": {STEP_INFEASIBLE: (0.48, 0.31), STEP_FEASIBLE: (2.17, 0.55), STEP_INSTANTIATION: (0.08, 0.03)},
}


def _no_log(message: str) -> None:
    pass


# --------------------------------------------------------------------------------------------
# draws and trials


@dataclass
class Draw:
    """One sampled start: TSR coordinates, perturbation, EE pose, arm configuration (None: IK failed)."""

    index: int
    b: np.ndarray
    pull_back_m: float
    rpy: np.ndarray
    X_WE: RigidTransform
    q_arm: np.ndarray | None


@dataclass
class Trial:
    draw: Draw
    q_full: np.ndarray
    feasible: bool
    failed_step: str | None
    reason_kind: str | None
    start_valid: bool
    timing_s: dict
    b_entry: np.ndarray
    X_activation: RigidTransform
    roadmap_samples: int | None = None
    #: Seconds per phase of each step: ``{"feasibility": {...}, "refinement": {...} or None}``.
    phases_s: dict = field(default_factory=dict)


class TaskBench:
    """One task's planner, its placed task and the draws of sec. VI-C."""

    def __init__(self, spec: BenchTaskSpec, *, scenario: Scenario | None = None, settings: RefinementSettings | None = None):
        self.spec = spec
        self.scenario = scenario or load_scenario(spec.scenario)
        self.settings = settings or RefinementSettings()
        self.planner = PlanningSubsystem(self.scenario, settings=self.settings)
        self.model = self.planner.model
        self.task_id = self._find_task()
        self.q_default = self.model.plant.GetDefaultPositions().copy()
        self.arm_indices = self.model.handles.arm_position_indices
        self.q_seed = self.q_default[self.arm_indices].copy()
        self.model.set_positions(self.q_default)
        self.task = self.planner.tasks()[self.task_id]  # placed at the objects' default poses
        self.task_number = list(TASKS).index(spec.key) if spec.key in TASKS else 0

    def _find_task(self) -> str:
        for task_id, task in self.planner.tasks().items():
            if task.template.name == self.spec.key:
                return task_id
        raise ScenarioError(f"{self.scenario.source}: no object with a '{self.spec.key}' task")

    def rng(self, seed: int) -> np.random.Generator:
        return np.random.default_rng([int(seed), self.task_number])

    def start_pose(self, b: np.ndarray, pull_back_m: float, rpy: np.ndarray) -> RigidTransform:
        """The activation pose of a draw (see the module docstring)."""
        poses = self.task.tsr.poses(b)
        X_entry = poses[0]
        approach = poses[1].translation() - X_entry.translation()
        norm = float(np.linalg.norm(approach))
        approach = approach / norm if norm > 1e-9 else None  # None: along the EE's z
        return activation_pose(X_entry, rpy, pull_back_m=pull_back_m, approach=approach)

    def draw(self, rng: np.random.Generator, index: int) -> Draw:
        b = self.task.tsr.sample(rng)
        pull_back = float(rng.uniform(*PULL_BACK_M))
        limits = np.asarray(self.spec.rpy_range)
        rpy = rng.uniform(-limits, limits)
        X_WE = self.start_pose(b, pull_back, rpy)
        self.model.set_positions(self.q_default)  # the frozen joints (hand, objects) at their defaults
        q_arm = solve_ik(self.model, X_WE, self.q_seed, collision_free=False)
        return Draw(index, b, pull_back, rpy, X_WE, None if q_arm is None else np.asarray(q_arm, dtype=float))

    def draws(self, seed: int):
        """The draws of ``seed``, in order, without end."""
        rng = self.rng(seed)
        index = 0
        while True:
            yield self.draw(rng, index)
            index += 1

    def full_configuration(self, q_arm: np.ndarray) -> np.ndarray:
        q = self.q_default.copy()
        q[self.arm_indices] = q_arm
        return q

    def run_trial(self, draw: Draw, *, classify_only: bool = False) -> Trial:
        """Plans from a draw. ``classify_only``: A1-A2 only (the feasible cell is already full)."""
        q_full = self.full_configuration(draw.q_arm)
        connector = self.planner.connector
        connector.set_configuration(q_full)
        start_valid = connector.check_configuration(draw.q_arm) is None  # not timed
        if classify_only:
            feasibility = check_feasibility(connector, self.task, q_full)
            timing = {"feasibility": feasibility.time_s, "refinement": None, "instantiation": None}
            samples, phases = None, {"feasibility": feasibility.phases_s, "refinement": None}
        else:
            result = self.planner.plan(self.task_id, q_full, settings=self.settings)
            feasibility, timing = result.feasibility, result.timing_s
            samples = len(result.refinement.samples) if result.refinement else None
            phases = result.phases_s
        return Trial(
            draw, q_full, feasibility.feasible, feasibility.failed_step,
            feasibility.reason.kind if feasibility.reason else None, start_valid, dict(timing),
            feasibility.b_entry.copy(), feasibility.X_activation, samples, phases,
        )

    def segments(self, trial: Trial) -> list[tuple[RigidTransform, RigidTransform, frozenset]]:
        """The EE paths of the trial's A1 + A2: activation -> entry -> ... -> last via point."""
        poses = self.task.tsr.poses(trial.b_entry)
        connector = self.planner.connector
        segments = [(trial.X_activation, poses[0], allowed_contacts(connector, self.task, 0))]
        for index in range(1, len(poses)):
            segments.append((poses[index - 1], poses[index], allowed_contacts(connector, self.task, index)))
        return segments


@dataclass
class TaskRun:
    spec: BenchTaskSpec
    infeasible: list[Trial] = field(default_factory=list)
    feasible: list[Trial] = field(default_factory=list)
    draws: int = 0
    ik_failures: int = 0
    surplus: int = 0  # trials whose cell was already full


def collect_trials(bench: TaskBench, trials: int, seed: int, *, max_draws: int | None = None, log: Callable[[str], None] = _no_log) -> TaskRun:
    """Draws until ``trials`` infeasible and ``trials`` feasible trials, or ``max_draws`` draws."""
    max_draws = max_draws if max_draws is not None else MAX_DRAWS_PER_TRIAL * trials
    run = TaskRun(bench.spec)
    tag = f"[{bench.spec.key}]"
    for draw in bench.draws(seed):
        if run.draws >= max_draws or (len(run.infeasible) >= trials and len(run.feasible) >= trials):
            break
        run.draws += 1
        if draw.q_arm is None:
            run.ik_failures += 1
            log(f"{tag} draw {draw.index}: IK failed, skipped")
            continue
        trial = bench.run_trial(draw, classify_only=len(run.feasible) >= trials)
        bucket = run.feasible if trial.feasible else run.infeasible
        kept = len(bucket) < trials
        if kept:
            bucket.append(trial)
        else:
            run.surplus += 1
        t = trial.timing_s
        if trial.feasible:
            what = f"feasible (A1-A2 {t['feasibility'] * 1e3:.1f} ms" + (
                f", B3-B4 {t['refinement'] * 1e3:.1f} ms)" if t["refinement"] is not None else ")")
        else:
            what = f"infeasible at {trial.failed_step}, {trial.reason_kind} ({t['feasibility'] * 1e3:.1f} ms)"
        log(f"{tag} draw {draw.index}: {what}{'' if kept else ', not needed'}; "
            f"infeasible {len(run.infeasible)}/{trials}, feasible {len(run.feasible)}/{trials}")
    for name, bucket in (("infeasible", run.infeasible), ("feasible", run.feasible)):
        if len(bucket) < trials:
            log(f"{tag} only {len(bucket)}/{trials} {name} trials in {run.draws} draws (cap {max_draws})")
    return run


def task_cells(run: TaskRun, trials: int) -> dict:
    infeasible = summarize([t.timing_s["feasibility"] for t in run.infeasible], target_n=trials)
    infeasible["failed_steps"] = counts(t.failed_step for t in run.infeasible)
    infeasible["reasons"] = counts(t.reason_kind for t in run.infeasible)
    # Starts already in collision (or singular) fail A1 at once; the rest had a path to check.
    infeasible["start_invalid"] = sum(not t.start_valid for t in run.infeasible)
    infeasible["valid_start_median_s"] = median([t.timing_s["feasibility"] for t in run.infeasible if t.start_valid])
    infeasible["phases"] = phase_cell([step_phases(t.phases_s, "feasibility") for t in run.infeasible])  # where the time goes
    feasible = summarize([t.timing_s["feasibility"] + t.timing_s["refinement"] for t in run.feasible], target_n=trials)
    feasible["a1_a2_median_s"] = median([t.timing_s["feasibility"] for t in run.feasible])
    feasible["b3_b4_median_s"] = median([t.timing_s["refinement"] for t in run.feasible])
    feasible["roadmap_samples_median"] = median([t.roadmap_samples for t in run.feasible])
    for name, step in (("phases", "A1-B4"), ("a1_a2_phases", "feasibility"), ("b3_b4_phases", "refinement")):
        feasible[name] = phase_cell([step_phases(t.phases_s, step) for t in run.feasible])
    instantiation = summarize([t.timing_s["instantiation"] for t in run.feasible], target_n=trials)
    return {STEP_INFEASIBLE: infeasible, STEP_FEASIBLE: feasible, STEP_INSTANTIATION: instantiation}


# --------------------------------------------------------------------------------------------
# the whole benchmark


def task_keys(trials: int, tasks: list[str] | None) -> list[str]:
    """The bench tasks asked for (default all, duplicates dropped), checked with the trial count."""
    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    keys = list(dict.fromkeys(tasks)) if tasks else list(TASKS)
    for key in keys:
        if key not in TASKS:
            raise ScenarioError(f"unknown bench task '{key}' (tasks: {', '.join(TASKS)})")
    return keys


def run_bench(
    trials: int = DEFAULT_TRIALS,
    *,
    seed: int = 0,
    tasks: list[str] | None = None,
    samples: int = RefinementSettings.max_samples,
    max_draws: int | None = None,
    baseline: bool = True,
    log: Callable[[str], None] = _no_log,
    scenario_suffix: str = "",
) -> dict:
    """Table II (and the baseline comparison) as the JSON dict of ``sct-drake bench``.

    ``scenario_suffix``: run each task on its scenario with this suffix (``_jaco2``: the same
    tasks on the JACO2's scenarios, ``mug_table_jaco2``, ...)."""
    keys = task_keys(trials, tasks)
    max_draws = max_draws if max_draws is not None else MAX_DRAWS_PER_TRIAL * trials
    settings = RefinementSettings(max_samples=samples, seed=seed)
    results: dict = {}
    baseline_results: dict = {}
    draws: dict = {}
    maps: dict = {}
    specs = {key: dataclasses.replace(TASKS[key], scenario=TASKS[key].scenario + scenario_suffix) for key in keys}
    for spec in specs.values():
        load_scenario(spec.scenario)  # an unknown scenario is refused before any work
    for key in keys:
        spec = specs[key]
        log(f"[{key}] building the planner for '{spec.scenario}'")
        bench = TaskBench(spec, settings=settings)
        reach_map = bench.planner.connector.reachability  # its shell refuses early; the verdicts are the map-free ones
        maps[key] = None if reach_map is None else ("shell only" if reach_map.meta.get("shell_only") else "cached map " + reach_map.meta["key"])
        run = collect_trials(bench, trials, seed, max_draws=max_draws, log=log)
        results[key] = task_cells(run, trials)
        draws[key] = {
            "scenario": spec.scenario,
            "draws": run.draws,
            "max_draws": max_draws,
            "ik_failures": run.ik_failures,
            "infeasible": len(run.infeasible),
            "feasible": len(run.feasible),
            "not_needed": run.surplus,
        }
        if baseline:
            log(f"[{key}] building the Drake baseline (DoDifferentialInverseKinematics + SceneGraphCollisionChecker)")
            drake_connector = DrakeBaselineConnector(bench.scenario, bench.planner.connector, tolerances=bench.task.tolerances)
            baseline_results[key] = compare_baseline(bench, drake_connector, run.infeasible + run.feasible, log=log)
    report = dict(results)
    if baseline:
        report["baseline"] = baseline_report(baseline_results)
    report["draws"] = draws
    report["settings"] = {
        "trials": trials,
        "seed": seed,
        "max_draws": max_draws,
        "refinement_samples": samples,
        "reachability": maps,
        "scenarios": {key: spec.scenario for key, spec in specs.items()},
        "pull_back_m": list(PULL_BACK_M),
        "rpy_range_rad": {key: list(TASKS[key].rpy_range) for key in keys},
        "orientation_perturbation": "EE frame: R_WE = R_W,entry * RollPitchYaw(r, p, y)",
    }
    return report


__all__ = [
    "PAPER_TABLE_II",
    "STEPS",
    "TASKS",
    "DrakeBaselineConnector",
    "TaskBench",
    "collect_trials",
    "format_table",
    "run_bench",
    "summarize",
]
