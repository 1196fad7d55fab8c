"""The simulated-user study's statistics and figures.

Never pooled over start types: per start type (feasible / infeasible), impairment level and
condition, a cell holds the success rate with its 95% Wilson interval (:func:`wilson`) and a
bootstrap one over the starts, the median time to success, mode switches, the share of time spent
switching, the intended effort (from the intended input, not the tremor), the futile time,
collisions and their bodies, the refusals and what followed them, the free-axis time and the
freedom left. Per pair of conditions, on the same starts: the paired success difference with its
cluster-bootstrap interval (``diff_ci``) and the exact McNemar p-value (``mcnemar_p``)
(:mod:`.paired`). Newcombe's unpaired interval (:func:`newcombe`, Newcombe 1998, Stat. Med. 17:873,
method 10) is kept for comparison. The calibration check: :func:`calibration`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sct_drake.experiments.statistics import counts, median, wilson_interval
from sct_drake.experiments.study.paired import cluster_bootstrap, median_ci, paired_difference
from sct_drake.experiments.table1.trial_log import parse_bool, parse_float

Z95 = 1.959963984540054
CONDITION_ORDER = ("default_only", "distance_only", "full", "fallback")
CONDITION_LABELS = {
    "default_only": "(a) no shared control",
    "distance_only": "(b) SCT by distance",
    "full": "(c) full framework",
    "fallback": "(d) full + fallback",
}
DIFFERENCES = tuple((a, b) for i, a in enumerate(CONDITION_ORDER) for b in CONDITION_ORDER[i + 1 :])
START_TYPES = ("feasible", "infeasible")
SUCCESS_PNG, TIME_PNG = "study_success.png", "study_time.png"
#: The calibration: able-bodied JACO users spend 17.4% of the execution time in mode switches
#: (Herlant, Holladay & Srinivasa, HRI 2016); the band the unimpaired user without shared control
#: must fall in (chosen: +-7.5 percentage points, about the spread between their tasks).
HERLANT_SWITCH_SHARE, CALIBRATION_BAND = 0.174, (0.10, 0.25)


#: The Wilson score interval of ``successes / n`` (None for n = 0): the experiments' one.
wilson = wilson_interval


def newcombe(k1: int, n1: int, k2: int, n2: int, z: float = Z95) -> dict | None:
    """``p1 - p2`` with Newcombe's hybrid score interval (method 10); None if a sample is empty."""
    a, b = wilson(k1, n1, z), wilson(k2, n2, z)
    if a is None or b is None:
        return None
    p1, p2 = k1 / n1, k2 / n2
    difference = p1 - p2
    lower = difference - math.sqrt((p1 - a[0]) ** 2 + (b[1] - p2) ** 2)
    upper = difference + math.sqrt((a[1] - p1) ** 2 + (p2 - b[0]) ** 2)
    return {"difference": difference, "ci95": [lower, upper]}


def _f(row, key):
    return parse_float(row.get(key))


def _clusters(rows: list[dict], key=None) -> list[list]:
    """Rows (or ``key(row)``) grouped by start (task, start): the bootstrap's clusters."""
    grouped: dict = {}
    for row in rows:
        grouped.setdefault((row["task"], row["start"]), []).append(row if key is None else key(row))
    return [grouped[k] for k in sorted(grouped)]


def _mean(values):
    values = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.mean(values)) if values else None


def _cell(rows: list[dict], seed: int = 0) -> dict:
    n = len(rows)
    won = [parse_bool(r.get("success")) for r in rows]
    wins = [r for r, w in zip(rows, won) if w]
    k = len(wins)
    interval = wilson(k, n)
    boot = cluster_bootstrap(_clusters(rows, lambda r: bool(parse_bool(r.get("success")))), lambda xs: sum(xs) / len(xs), seed=seed)
    effort, effort_ci = median_ci(_clusters(rows, lambda r: _f(r, "intended_effort")), seed=seed)
    time_s, time_ci = median_ci(_clusters(wins, lambda r: _f(r, "time_s")), seed=seed)
    refused = [r for r in rows if (_f(r, "refusals") or 0) > 0]
    after = [r for r in refused if parse_bool(r.get("success"))]
    collided = [r for r in rows if r.get("reason") == "collision"]
    futile = _mean(_f(r, "futile_s") for r in rows)
    return {
        "n": n,
        "clusters": len(_clusters(rows)),
        "successes": k,
        "success": k / n if n else None,
        "success_ci": list(interval) if interval else None,
        "success_ci_bootstrap": list(boot) if boot else None,
        "time_to_success_s": time_s,
        "time_to_success_ci": time_ci,
        "mode_switches": _mean(_f(r, "mode_switches") for r in rows),
        "switch_time_share": _mean(_f(r, "switch_time_share") for r in rows),
        "intended_effort": effort,
        "intended_effort_ci": effort_ci,
        "futile_time_s": futile,
        "collisions": len(collided),
        "collision_bodies": counts(r.get("collision_bodies") or r.get("detail") for r in collided),
        "refused_trials": len(refused),
        "success_after_refusal": len(after),
        "time_to_success_after_refusal_s": median(_f(r, "time_s") for r in after),
        "guided_trials": sum(1 for r in rows if parse_bool(r.get("guided"))),
        "free_axis_s": _mean(_f(r, "free_axis_s") for r in rows),
        "freedom": median(_f(r, "freedom") for r in rows),
        "reasons": counts(r.get("reason") for r, w in zip(rows, won) if not w),
        # the names the figures read
        "success_rate": k / n if n else None,
        "ci95": list(interval) if interval else None,
        "median_time_s": time_s,
        "mean_futile_s": futile,
    }


def _start_type(row) -> str:
    return "feasible" if parse_bool(row.get("start_feasible")) else "infeasible"


def _pairs(rows: list[dict], seed: int) -> dict:
    """``{"first - second": paired_difference}`` on the (task, start, user) both conditions ran."""
    by_key = {(r["task"], r["start"], str(r.get("user", 0)), r["condition"]): bool(parse_bool(r.get("success"))) for r in rows}
    out = {}
    for first, second in DIFFERENCES:
        clusters: dict = {}
        for task, start, user, condition in by_key:
            if condition == first and (task, start, user, second) in by_key:
                clusters.setdefault((task, start), []).append((by_key[(task, start, user, first)], by_key[(task, start, user, second)]))
        if clusters:
            out[f"{first} - {second}"] = paired_difference([clusters[k] for k in sorted(clusters)], seed=seed)
    return out


def calibration(cells: dict) -> dict | None:
    """The unimpaired user without shared control: its share of time in mode switches on the
    successful trials of the feasible starts against Herlant et al. (HRI 2016)."""
    cell = cells.get("feasible", {}).get("none", {}).get("default_only")
    if not cell:
        return None
    share = cell.get("switch_time_share_successes")
    return {
        "measured": share,
        "published": HERLANT_SWITCH_SHARE,
        "band": list(CALIBRATION_BAND),
        "within": share is not None and CALIBRATION_BAND[0] <= share <= CALIBRATION_BAND[1],
        "source": "Herlant, Holladay & Srinivasa, HRI 2016: 17.4% of execution time in mode switches (able-bodied, JACO)",
    }


def summarize_study(rows: list[dict], levels: list[str], seed: int = 0) -> dict:
    """Cells and paired differences per start type and level, levels in ``levels``' order; the
    success per task; the calibration check."""
    report = {"trials": len(rows), "clusters": len({(r["task"], r["start"]) for r in rows}), "cells": {}, "pairs": {}, "per_task": {}}
    for kind in START_TYPES:
        typed = [r for r in rows if _start_type(r) == kind]
        for level in levels:
            at = [r for r in typed if r["impairment"] == level]
            if not at:
                continue
            cells = {c: _cell([r for r in at if r["condition"] == c], seed) for c in CONDITION_ORDER if any(r["condition"] == c for r in at)}
            base = [r for r in at if r["condition"] == "default_only" and parse_bool(r.get("success"))]
            if "default_only" in cells:
                cells["default_only"]["switch_time_share_successes"] = _mean(_f(r, "switch_time_share") for r in base)
            report["cells"].setdefault(kind, {})[level] = cells
            report["pairs"].setdefault(kind, {})[level] = _pairs(at, seed)
            for task in sorted({r["task"] for r in at}):
                report["per_task"].setdefault(task, {}).setdefault(kind, {})[level] = {
                    c: {
                        "n": len(x := [r for r in at if r["task"] == task and r["condition"] == c]),
                        "successes": sum(bool(parse_bool(r.get("success"))) for r in x),
                    }
                    for c in CONDITION_ORDER
                    if any(r["condition"] == c for r in at)
                }
    report["calibration"] = calibration(report["cells"])
    return report


def format_summary(report: dict) -> str:
    """The cells per start type as a text table, then the paired differences."""
    fmt = lambda v, d=1: "-" if v is None else f"{v:.{d}f}"  # noqa: E731
    lines = []
    for kind, by_level in report["cells"].items():
        lines.append(f"{kind} starts")
        lines.append(
            f"{'impairment':<19} {'condition':<22} {'n':>4} {'success':>7} {'95% CI':>13} {'t s':>5} {'switch':>6} {'share':>5} {'effort':>6} {'futile':>6} {'refused>ok':>10}"
        )
        for level, by_condition in by_level.items():
            for condition, cell in by_condition.items():
                ci = cell["success_ci"] or [math.nan, math.nan]
                lines.append(
                    f"{level:<19} {CONDITION_LABELS[condition]:<22} {cell['n']:>4} {fmt(cell['success'], 2):>7} "
                    f"{f'[{ci[0]:.2f},{ci[1]:.2f}]':>13} {fmt(cell['time_to_success_s']):>5} {fmt(cell['mode_switches']):>6} "
                    f"{fmt(cell['switch_time_share'], 2):>5} {fmt(cell['intended_effort']):>6} {fmt(cell['futile_time_s']):>6} "
                    f"{cell['success_after_refusal']:>4}/{cell['refused_trials']:<5}"
                )
            for name, d in report["pairs"].get(kind, {}).get(level, {}).items():
                if d["diff"] is not None:
                    ci = d["diff_ci"] or [math.nan, math.nan]
                    lines.append(
                        f"{'':<19} {name:<36} {d['diff']:+.2f} [{ci[0]:+.2f}, {ci[1]:+.2f}] discordant {d['discordant']} McNemar p={d['mcnemar_p']:.3g}"
                    )
    cal = report.get("calibration")
    if cal:
        lines.append(
            f"calibration: switch-time share of the unimpaired user without shared control {fmt(cal['measured'], 3)} "
            f"vs {cal['published']} (band {cal['band']}): {'within' if cal['within'] else 'NOT within'}"
        )
    return "\n".join(lines)


#: How each failure reason is drawn in the success figure (hatch), in stacking order.
REASON_HATCHES = {"refused": "//", "gave up": "oo", "stuck": "..", "collision": "xx", "joint limit": "--", "time out": "\\\\"}


def _pooled(cells: dict, condition: str, key: str) -> float | None:
    """``key`` of ``condition`` over the impairment levels, weighted by the trials."""
    pairs = [(cell[condition][key], cell[condition]["n"]) for cell in cells.values() if condition in cell and cell[condition].get(key) is not None]
    total = sum(n for _, n in pairs)
    return sum(v * n for v, n in pairs) / total if total else None


def _failure_reasons(cells: dict, condition: str) -> dict:
    reasons: dict = {}
    for cell in cells.values():
        for reason, count in (cell.get(condition, {}).get("reasons") or {}).items():
            reasons[reason] = reasons.get(reason, 0) + count
    return dict(sorted(reasons.items(), key=lambda item: -item[1]))


def _why(cells: dict) -> str:
    """Each condition's main failure reason and its share of the condition's failures."""
    parts = []
    for condition in CONDITION_ORDER:
        reasons = _failure_reasons(cells, condition)
        if reasons:
            reason, count = next(iter(reasons.items()))
            parts.append(f"{CONDITION_LABELS[condition][:3]} {reason} {100 * count / sum(reasons.values()):.0f}%")
    return "main failure reason (share of the failures): " + ", ".join(parts)


def write_figures(report: dict, out_dir: Path, start_type: str = "feasible") -> list[str]:
    """Success rate (Wilson intervals) with every failure stacked by its reason, and times (median
    time to complete, mean futile time), by condition and impairment on the starts of
    ``start_type``, pooled over the tasks: two PNG files in ``out_dir`` (``_infeasible`` added to
    their names for the infeasible starts), each titled with its takeaway and saying why a
    condition lies where it does (its failure reasons)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sct_drake.experiments.study.tables import combined_levels

    # The combined levels here; the single-type ablation has a figure of its own (ablation_figure.py).
    cells = {level: cell for level, cell in report["cells"].get(start_type, {}).items() if level in combined_levels(report)}
    if not cells:
        return []
    levels = list(cells)
    suffix = "" if start_type == "feasible" else f"_{start_type}"
    width = 0.8 / len(CONDITION_ORDER)
    x = np.arange(len(levels))
    colors = {condition: f"C{i}" for i, condition in enumerate(CONDITION_ORDER)}
    paths = []
    figure, axis = plt.subplots(figsize=(9.5, 6.0), layout="constrained")
    for i, condition in enumerate(CONDITION_ORDER):
        at = x + (i - (len(CONDITION_ORDER) - 1) / 2) * width
        by_level = [cells[level].get(condition, {}) for level in levels]
        rate = np.array([np.nan if c.get("success_rate") is None else c["success_rate"] for c in by_level])
        low = np.array([0 if c.get("ci95") is None else max(r - c["ci95"][0], 0.0) for r, c in zip(np.nan_to_num(rate), by_level)])
        high = np.array([0 if c.get("ci95") is None else max(c["ci95"][1] - r, 0.0) for r, c in zip(np.nan_to_num(rate), by_level)])
        axis.bar(at, rate, width, color=colors[condition], label=CONDITION_LABELS[condition])
        bottom = np.nan_to_num(rate).copy()
        for reason, hatch in REASON_HATCHES.items():  # the failures above the successes, by reason
            share = np.array([(c.get("reasons") or {}).get(reason, 0) / c["n"] if c.get("n") else 0.0 for c in by_level])
            axis.bar(at, share, width, bottom=bottom, color="white", edgecolor=colors[condition], hatch=hatch, linewidth=0.8)
            bottom += share
        axis.errorbar(at, rate, yerr=[low, high], fmt="none", ecolor="black", capsize=3)
    reason_handles = [
        matplotlib.patches.Patch(facecolor="white", edgecolor="0.3", hatch=hatch, label=f"failed: {reason}")
        for reason, hatch in REASON_HATCHES.items()
    ]
    condition_handles, _ = axis.get_legend_handles_labels()
    figure.legend(handles=condition_handles + reason_handles, fontsize=7.5, loc="outside lower center", ncols=4)
    axis.set_xticks(x, levels)
    axis.set_ylim(0, 1.02)
    axis.set_ylabel("share of the trials (solid: success, 95% Wilson CI)")
    hardest = levels[-1]
    best = max(CONDITION_ORDER, key=lambda c: cells[hardest].get(c, {}).get("success_rate") or -1.0)
    refused = _failure_reasons(cells, "full").get("refused", 0)
    full_failures = sum(_failure_reasons(cells, "full").values())
    takeaway = f"Under {hardest} impairment {CONDITION_LABELS[best]} succeeds most ({cells[hardest][best]['success_rate']:.0%})"
    if full_failures and refused / full_failures >= 0.5:
        takeaway += f"; (c) lies below (b) because {refused / full_failures:.0%} of its failures are refusals"
    trials = sum(c.get("n", 0) for cell in cells.values() for c in cell.values())
    figure.suptitle(f"{start_type.capitalize()} starts. {takeaway}\n{_why(cells)} ({trials} trials)", fontsize=9)
    axis.set_xlabel(
        "impairment\n\nrefused: A1-A2 predicted the task infeasible from where the user asked, so (c) and (d) did not start it; the user\n"
        "then moved and retried, or took the fallback's suggestion in (d); (a) and (b) do not check: they try anyway",
        fontsize=8,
    )
    path = out_dir / SUCCESS_PNG.replace(".png", f"{suffix}.png")
    figure.savefig(path, dpi=120)
    plt.close(figure)
    paths.append(str(path))
    figure, axes = plt.subplots(1, 2, figsize=(10, 4.4))
    for panel, key, label in (
        (axes[0], "median_time_s", "median time to complete (s, successes)"),
        (axes[1], "mean_futile_s", "mean futile time per trial (s)"),
    ):
        for i, condition in enumerate(CONDITION_ORDER):
            values = [cells[level].get(condition, {}).get(key) for level in levels]
            panel.bar(
                x + (i - (len(CONDITION_ORDER) - 1) / 2) * width,
                [np.nan if v is None else v for v in values],
                width,
                color=colors[condition],
                label=CONDITION_LABELS[condition],
            )
        panel.set_xticks(x, levels)
        panel.set_xlabel("impairment")
        panel.set_ylabel(label)
    axes[0].legend(fontsize=8)
    futile = {condition: _pooled(cells, condition, "mean_futile_s") for condition in CONDITION_ORDER}
    least = min((c for c in CONDITION_ORDER if futile[c] is not None), key=lambda c: futile[c], default=None)
    if least is not None:
        others = ", ".join(f"{CONDITION_LABELS[c][:3]} {futile[c]:.1f} s" for c in CONDITION_ORDER if c != least and futile[c] is not None)
        why = " (a refusal spares the user the approach to a task that cannot succeed)" if _failure_reasons(cells, least).get("refused") else ""
        title = f"{CONDITION_LABELS[least]} wastes the least time on failing trials: {futile[least]:.1f} s per trial against {others}{why}"
    else:
        title = "Time to complete and futile time"
    figure.suptitle(f"{start_type.capitalize()} starts. {title}", fontsize=9)
    figure.tight_layout()
    path = out_dir / TIME_PNG.replace(".png", f"{suffix}.png")
    figure.savefig(path, dpi=120)
    plt.close(figure)
    paths.append(str(path))
    return paths
