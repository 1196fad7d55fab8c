"""``sct-drake bench``: the computation-time benchmark of the paper (sec. VI-C, Table II).

For each task (Mug, Container, Drawer-H) start configurations are drawn as in sec. VI-C
(:meth:`TaskBench.draw`) and the planner (:meth:`PlanningSubsystem.plan`) is run from each, until N
infeasible and N feasible trials are collected (N = ``--trials``) or the draws run out. Cells hold
the times of ``A1-A2 (infeasible)``, ``A1-B4 (feasible)`` and ``B5 (feasible)`` with their phases;
the Drake baseline (:mod:`sct_drake.experiments.table2.baseline`) is timed on the same paths.
The draw, the cells and the JSON: docs/design-notes.md (and docs/cli-json.md).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

from sct_drake.experiments.statistics import counts, median, summarize
from sct_drake.experiments.table2.baseline import DrakeBaselineConnector, baseline_report, compare_baseline
from sct_drake.experiments.table2.table import format_table, phase_cell, step_phases
from sct_drake.experiments.table2.tasks import (  # noqa: F401 (re-exported: the benchmark's tasks)
    DEFAULT_TRIALS,
    MAX_DRAWS_PER_TRIAL,
    PAPER_TABLE_II,
    PULL_BACK_M,
    STEP_FEASIBLE,
    STEP_INFEASIBLE,
    STEP_INSTANTIATION,
    STEPS,
    TASKS,
    BenchTaskSpec,
    Draw,
    TaskBench,
    Trial,
    _no_log,
)
from sct_drake.planning import RefinementSettings
from sct_drake.scene.scenario import ScenarioError, load_scenario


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
                f", B3-B4 {t['refinement'] * 1e3:.1f} ms)" if t["refinement"] is not None else ")"
            )
        else:
            what = f"infeasible at {trial.failed_step}, {trial.reason_kind} ({t['feasibility'] * 1e3:.1f} ms)"
        log(
            f"{tag} draw {draw.index}: {what}{'' if kept else ', not needed'}; "
            f"infeasible {len(run.infeasible)}/{trials}, feasible {len(run.feasible)}/{trials}"
        )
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


__all__ = ["PAPER_TABLE_II", "STEPS", "TASKS", "DrakeBaselineConnector", "TaskBench", "collect_trials", "format_table", "run_bench", "summarize"]
