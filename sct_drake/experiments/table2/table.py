"""The text of ``sct-drake bench`` (Table II, the draws, the baseline) and where the time goes.

Where the time goes: every trial's steps report their seconds per phase
(``PlanResult.phases_s``: IK, collision queries, controller rollouts, reachability-map queries and
the rest, :mod:`sct_drake.planning.phases`). :func:`phase_cell` summarises a cell's trials: the
median seconds of each phase over the trials (``median_s``) and each phase's share of the cell's
total time (``share``: the sum over trials of the phase over the sum of the step times, which the
few slow trials dominate, where the median shows the typical trial).
"""

from __future__ import annotations

import numpy as np

from sct_drake.planning.phases import PHASES, add_phases

#: The phases in the order they are printed (``other``: what no phase timed).
PHASE_COLUMNS = (*PHASES, "other")


def phase_cell(per_trial: list[dict]) -> dict:
    """``{"median_s": {phase: s}, "share": {phase: fraction}, "n": trials}`` of per-trial phase
    seconds (None entries skipped)."""
    rows = [row for row in per_trial if row]
    if not rows:
        return {"median_s": {name: None for name in PHASE_COLUMNS}, "share": {name: None for name in PHASE_COLUMNS}, "n": 0}
    total = sum(sum(row.values()) for row in rows)
    return {
        "median_s": {name: float(np.median([row.get(name, 0.0) for row in rows])) for name in PHASE_COLUMNS},
        "share": {name: (sum(row.get(name, 0.0) for row in rows) / total if total > 0 else 0.0) for name in PHASE_COLUMNS},
        "n": len(rows),
    }


def step_phases(trial_phases: dict, step: str) -> dict | None:
    """A trial's phase seconds for a bench step: A1-A2 (``feasibility``), B3-B4 (``refinement``)
    or both added (``A1-B4``)."""
    if step == "A1-B4":
        return add_phases(trial_phases.get("feasibility"), trial_phases.get("refinement"))
    return trial_phases.get(step)


def format_phases(report: dict) -> list[str]:
    """The lines of the "where the time goes" table: per task and step, each phase's median ms per
    trial and its share of the step's time."""
    from sct_drake.experiments.table2.tasks import STEP_FEASIBLE, STEP_INFEASIBLE, TASKS

    keys = [key for key in TASKS if key in report]
    lines = [
        "Where the time goes: median ms per trial (share of the step's total time over its trials)",
        f"{'task':<11}{'step':<22}" + "".join(f"{name:>15}" for name in PHASE_COLUMNS),
    ]
    for key in keys:
        label = TASKS[key].label
        for step, name in ((STEP_INFEASIBLE, "phases"), (STEP_FEASIBLE, "phases"), (STEP_FEASIBLE, "a1_a2_phases"), (STEP_FEASIBLE, "b3_b4_phases")):
            cell = report[key][step].get(name)
            if not cell or not cell["n"]:
                continue
            title = {"phases": step, "a1_a2_phases": "  of which A1-A2", "b3_b4_phases": "  of which B3-B4"}[name]
            row = f"{label:<11}{title:<22}"
            for phase in PHASE_COLUMNS:
                row += f"{cell['median_s'][phase] * 1e3:>8.1f} ({cell['share'][phase] * 100:>3.0f}%)"
            lines.append(row)
            label = ""
    return lines


def _ms(value: float | None, digits: int = 1) -> str:
    return "-" if value is None else f"{value * 1e3:.{digits}f}"


def format_table(report: dict) -> str:
    """The text of ``sct-drake bench``: Table II beside the paper's, the draws, where the time
    goes (:func:`format_phases`) and the baseline."""
    from sct_drake.experiments.table2.tasks import PAPER_TABLE_II, STEP_FEASIBLE, STEP_INFEASIBLE, STEP_INSTANTIATION, STEPS, TASKS

    keys = [key for key in TASKS if key in report]
    width = 30
    lines = [
        "Table II: computation time (ms). ours: median [mean ± std] (n); paper: mean ± std over 20 trials",
        f"{'step':<22}" + "".join(f"{TASKS[k].label:<{width}}" for k in keys),
    ]
    for step in STEPS:
        row = f"{step:<22}"
        paper = f"{'  paper':<22}"
        for key in keys:
            cell = report[key][step]
            digits = 2 if step == STEP_INSTANTIATION else 1
            text = f"{_ms(cell['median_s'], digits)} [{_ms(cell['mean_s'], digits)} ± {_ms(cell['std_s'], digits)}] ({cell['n']})"
            if cell.get("short"):
                text += " SHORT"
            row += f"{text:<{width}}"
            mean, std = PAPER_TABLE_II[key][step]
            paper += f"{f'{mean * 1e3:.0f} ± {std * 1e3:.0f}':<{width}}"
        lines += [row, paper]
    lines.append("")
    for key in keys:
        d = report["draws"][key]
        inf = report[key][STEP_INFEASIBLE]
        steps = ", ".join(f"{k} {v}" for k, v in inf["failed_steps"].items()) or "-"
        reasons = ", ".join(f"{k} {v}" for k, v in inf["reasons"].items()) or "-"
        lines.append(
            f"{TASKS[key].label}: {d['draws']} draws (cap {d['max_draws']}), {d['ik_failures']} IK failures; "
            f"infeasible {d['infeasible']} ({steps}; {reasons}; start invalid {inf['start_invalid']}), feasible {d['feasible']}"
        )
        if inf["n"]:
            lines.append(f"  infeasible from a valid start: A1-A2 median {_ms(inf['valid_start_median_s'])} ms")
        feas = report[key][STEP_FEASIBLE]
        if feas["n"]:
            lines.append(
                f"  feasible: A1-A2 median {_ms(feas['a1_a2_median_s'])} ms, B3-B4 median {_ms(feas['b3_b4_median_s'])} ms, "
                f"roadmap samples median {feas['roadmap_samples_median']:.0f}"
            )
    lines += ["", *format_phases(report)]
    base = report.get("baseline")
    if base:
        lines += ["", "Baseline (Drake DoDifferentialInverseKinematics + SceneGraphCollisionChecker) over the same A1+A2 EE paths:"]
        lines.append(f"{'task':<12}{'ours ms':>10}{'Drake ms':>10}{'ratio':>8}{'ratio/wp':>10}{'ours wp':>9}{'Drake wp':>10}{'agree':>7}")
        for key, s in base["per_task"].items():
            wp = s["per_waypoint"]
            ratio = "-" if s["ratio_median"] is None else f"{s['ratio_median']:.1f}x"
            ratio_wp = "-" if wp["ratio_median"] is None else f"{wp['ratio_median']:.1f}x"
            agree = "-" if s["agreement"] is None else f"{s['agreement'] * 100:.0f}%"
            lines.append(
                f"{TASKS[key].label:<12}{_ms(s['ours']['median_s'], 2):>10}{_ms(s['drake']['median_s'], 2):>10}{ratio:>8}"
                f"{ratio_wp:>10}{wp['ours_waypoints_median'] or 0:>9.0f}{wp['drake_waypoints_median'] or 0:>10.0f}{agree:>7}"
            )
        if base["ratio_median"] is not None:
            lines.append(f"ratio = median over trials of baseline time / our time; overall (median of the tasks): {base['ratio_median']:.1f}x")
        lines.append("agree = share of trials where the baseline's verdict is ours (same waypoints, tolerances, posture, checks)")
        for key, s in base["per_task"].items():
            for d in s["disagreements"]:
                lines.append(
                    f"  {TASKS[key].label} trial {d['trial']}: from segment {d['segment']} waypoint {d['waypoint']}, "
                    f"ours {'passes' if d['ours']['success'] else d['ours']['kind']}, "
                    f"Drake {'passes' if d['drake']['success'] else d['drake']['kind']}"
                )
    return "\n".join(lines)
