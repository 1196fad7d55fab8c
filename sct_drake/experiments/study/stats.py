"""The simulated-user study's statistics and figures.

Per cell (impairment level x condition, per task and pooled over the tasks): the success rate
with its 95% Wilson score interval (:func:`wilson`), the median time to complete of the
successes, the mean futile time per trial (time spent on trials that failed), the median input
effort, the median freedom left and the failure reasons. Differences of success rates between
conditions, (b) - (c) and (a) - (c), with Newcombe's hybrid score interval (:func:`newcombe`,
Newcombe 1998, Stat. Med. 17:873, method 10). The conditions share their starts and user seeds,
so the trials are paired; this interval treats them as independent samples, which for positively
correlated outcomes makes it wider than a paired one (conservative).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sct_drake.experiments.statistics import counts, median, wilson_interval
from sct_drake.experiments.table1.trial_log import parse_bool, parse_float

Z95 = 1.959963984540054
CONDITION_ORDER = ("default_only", "distance_only", "full")
CONDITION_LABELS = {"default_only": "(a) no shared control", "distance_only": "(b) SCT by distance", "full": "(c) full framework"}
DIFFERENCES = (("distance_only", "full"), ("default_only", "full"))
SUCCESS_PNG, TIME_PNG = "study_success.png", "study_time.png"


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


def _cell(rows: list[dict]) -> dict:
    n = len(rows)
    wins = [r for r in rows if parse_bool(r.get("success"))]
    k = len(wins)
    futile = [parse_float(r.get("futile_s")) or 0.0 for r in rows]
    interval = wilson(k, n)
    return {
        "n": n,
        "successes": k,
        "success_rate": k / n if n else None,
        "ci95": list(interval) if interval else None,
        "median_time_s": median(parse_float(r.get("time_s")) for r in wins),
        "mean_futile_s": float(np.mean(futile)) if n else None,
        "median_effort": median(parse_float(r.get("effort")) for r in rows),
        "median_freedom": median(parse_float(r.get("freedom")) for r in rows),
        "reasons": counts(r.get("reason") for r in rows if not parse_bool(r.get("success"))),
    }


def _cells(rows: list[dict]) -> dict:
    """``{impairment: {condition: cell}}`` of ``rows``."""
    grouped: dict = {}
    for row in rows:
        grouped.setdefault(row["impairment"], {}).setdefault(row["condition"], []).append(row)
    return {level: {c: _cell(grouped[level][c]) for c in CONDITION_ORDER if c in grouped[level]} for level in grouped}


def _differences(cells: dict) -> dict:
    out = {}
    for level, by_condition in cells.items():
        for first, second in DIFFERENCES:
            if first in by_condition and second in by_condition:
                a, b = by_condition[first], by_condition[second]
                out.setdefault(level, {})[f"{first} - {second}"] = newcombe(a["successes"], a["n"], b["successes"], b["n"])
    return out


def summarize_study(rows: list[dict], levels: list[str]) -> dict:
    """Cells and differences, pooled over the tasks (``all``) and per task, levels in ``levels``' order."""

    def ordered(cells):
        return {level: cells[level] for level in levels if level in cells}

    report = {"trials": len(rows), "pooled": {}, "per_task": {}}
    pooled = ordered(_cells(rows))
    report["pooled"] = {"cells": pooled, "differences": _differences(pooled)}
    for task in sorted({r["task"] for r in rows}):
        cells = ordered(_cells([r for r in rows if r["task"] == task]))
        report["per_task"][task] = {"cells": cells, "differences": _differences(cells)}
    return report


def format_summary(report: dict) -> str:
    """The pooled cells as a text table."""
    lines = [
        f"{'impairment':<10} {'condition':<24} {'n':>4} {'success':>8} {'95% CI':>15} {'time s':>7} {'futile s':>9} {'effort':>7} {'freedom':>8}"
    ]
    for level, by_condition in report["pooled"]["cells"].items():
        for condition, cell in by_condition.items():
            ci = cell["ci95"] or [math.nan, math.nan]
            fmt = lambda v, d=1: "-" if v is None else f"{v:.{d}f}"  # noqa: E731
            lines.append(
                f"{level:<10} {CONDITION_LABELS[condition]:<24} {cell['n']:>4} {fmt(cell['success_rate'], 2):>8} "
                f"{f'[{ci[0]:.2f}, {ci[1]:.2f}]':>15} {fmt(cell['median_time_s']):>7} {fmt(cell['mean_futile_s']):>9} "
                f"{fmt(cell['median_effort']):>7} {fmt(cell['median_freedom'], 3):>8}"
            )
        for name, diff in report["pooled"]["differences"].get(level, {}).items():
            if diff:
                lines.append(f"{'':<10} {name:<24} {diff['difference']:+.2f} [{diff['ci95'][0]:+.2f}, {diff['ci95'][1]:+.2f}]")
    return "\n".join(lines)


#: How each failure reason is drawn in the success figure (hatch), in stacking order.
REASON_HATCHES = {"refused": "//", "stuck": "..", "collision": "xx", "joint limit": "--", "time out": "\\\\"}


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


def write_figures(report: dict, out_dir: Path) -> list[str]:
    """Success rate (Wilson intervals) with every failure stacked by its reason, and times (median
    time to complete, mean futile time), by condition and impairment, pooled over the tasks: two
    PNG files in ``out_dir``, each titled with its takeaway and saying why a condition lies where
    it does (its failure reasons)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = report["pooled"]["cells"]
    levels = list(cells)
    width = 0.8 / len(CONDITION_ORDER)
    x = np.arange(len(levels))
    colors = {condition: f"C{i}" for i, condition in enumerate(CONDITION_ORDER)}
    paths = []
    figure, axis = plt.subplots(figsize=(9.5, 6.0), layout="constrained")
    for i, condition in enumerate(CONDITION_ORDER):
        at = x + (i - 1) * width
        by_level = [cells[level].get(condition, {}) for level in levels]
        rate = np.array([np.nan if c.get("success_rate") is None else c["success_rate"] for c in by_level])
        low = np.array([0 if c.get("ci95") is None else r - c["ci95"][0] for r, c in zip(np.nan_to_num(rate), by_level)])
        high = np.array([0 if c.get("ci95") is None else c["ci95"][1] - r for r, c in zip(np.nan_to_num(rate), by_level)])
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
    figure.suptitle(f"{takeaway}\n{_why(cells)} ({report['trials']} trials)", fontsize=9)
    axis.set_xlabel(
        "impairment\n\nrefused: A1-A2 predicted the task infeasible from where the user asked, so (c) did not start it and the trial\n"
        "ended there; (a) and (b) do not check: they try anyway, and sometimes succeed, sometimes get stuck or collide",
        fontsize=8,
    )
    path = out_dir / SUCCESS_PNG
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
                x + (i - 1) * width, [np.nan if v is None else v for v in values], width, color=colors[condition], label=CONDITION_LABELS[condition]
            )
        panel.set_xticks(x, levels)
        panel.set_xlabel("impairment")
        panel.set_ylabel(label)
    axes[0].legend(fontsize=8)
    futile = {condition: _pooled(cells, condition, "mean_futile_s") for condition in CONDITION_ORDER}
    least = min((c for c in CONDITION_ORDER if futile[c] is not None), key=lambda c: futile[c], default=None)
    if least is not None:
        others = ", ".join(f"{CONDITION_LABELS[c][:3]} {futile[c]:.1f} s" for c in CONDITION_ORDER if c != least and futile[c] is not None)
        why = " (a refused trial ends at the refusal)" if _failure_reasons(cells, least).get("refused") else ""
        title = f"{CONDITION_LABELS[least]} wastes the least time on failing trials: {futile[least]:.1f} s per trial against {others}{why}"
    else:
        title = "Time to complete and futile time"
    figure.suptitle(title, fontsize=9)
    figure.tight_layout()
    path = out_dir / TIME_PNG
    figure.savefig(path, dpi=120)
    plt.close(figure)
    paths.append(str(path))
    return paths


def figures_from(metrics_path, out_dir) -> list[str]:
    """The study's figures drawn again from a written report (``study_metrics.json``, no trial
    runs) into ``out_dir``; ``OptionError`` naming the file if it is not one."""
    import json

    from sct_drake.errors import OptionError

    path = Path(metrics_path)
    try:
        report = json.loads(path.read_text())
        report["pooled"]["cells"], report["trials"]
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise OptionError(f"--figures-from {path}: not a study report ({getattr(error, 'strerror', None) or error})") from None
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return write_figures(report, out)
