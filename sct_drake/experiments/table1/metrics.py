"""The paper's metrics of a sweep (sec. VI-A, Table I), computed from the trial log's rows.

Metrics (the paper's, sec. VI-A; positive = predicted to fail, ground truth = ``failed``):
accuracy = correct predictions / trials; recall = true positives / ground-truth failures;
precision = true positives / predicted failures; ``failure_share`` = failures / trials; a zero
denominator gives ``None`` (JSON null). A row whose ``valid`` column is false (the trial found no
start configuration by IK, so no SCT was activated and nothing was predicted) stays in the CSV
but is not a trial of the metrics or the plots (:func:`valid_rows`); the report counts such rows
as ``invalid``. Written to ``OUT/metrics.json`` together with the counts (trials, failed,
predicted_fail, tp, fp, tn, fn), per-group metrics (drawer-v: per ``cell_x``; mug: per
``start``), mean timings, the reasons' counts and Table I's values of the paper
(:func:`metrics_report`).
"""

from __future__ import annotations

import re
from collections import Counter
from typing import Iterable, Sequence

from sct_drake.experiments.table1.trial_log import parse_bool, parse_float

# Table I of the paper: trials (failed), accuracy, recall, precision of the infeasibility prediction.
PAPER_TABLE_I = {
    "drawer-v": {"label": "Simulation (Drawer-V)", "trials": 447, "failed": 280, "accuracy": 0.76, "recall": 0.89, "precision": 0.76},
    "mug": {"label": "Real robot (Mug)", "trials": 20, "failed": 9, "accuracy": 0.80, "recall": 0.89, "precision": 0.73},
}


def _ratio(num: int, den: int) -> float | None:
    return num / den if den else None


def compute_metrics(rows: Iterable[dict]) -> dict:
    """The paper's prediction metrics over ``rows`` (dicts with ``predicted_fail`` and ``failed``).

    Positive = predicted to fail. Returns ``trials``, ``failed``, ``predicted_fail``, ``tp``,
    ``fp``, ``tn``, ``fn``, ``accuracy``, ``recall``, ``precision``, ``failure_share`` (``None``
    where the denominator is zero). Values may be bools or their CSV text.
    """
    tp = fp = tn = fn = 0
    for row in rows:
        predicted = parse_bool(row.get("predicted_fail"))
        failed = parse_bool(row.get("failed"))
        if predicted is None or failed is None:
            raise ValueError(f"row {row.get('trial_id', '?')}: predicted_fail and failed must be booleans")
        if predicted and failed:
            tp += 1
        elif predicted:
            fp += 1
        elif failed:
            fn += 1
        else:
            tn += 1
    trials = tp + fp + tn + fn
    failed = tp + fn
    predicted_fail = tp + fp
    return {
        "trials": trials,
        "failed": failed,
        "predicted_fail": predicted_fail,
        "tp": tp,
        "fp": fp,
        "tn": tn,
        "fn": fn,
        "accuracy": _ratio(tp + tn, trials),
        "recall": _ratio(tp, failed),
        "precision": _ratio(tp, predicted_fail),
        "failure_share": _ratio(failed, trials),
    }


def metric_intervals(metrics: dict) -> dict:
    """Wilson 95 % intervals (``experiments.statistics.wilson_interval``) of a
    :func:`compute_metrics` result's accuracy, recall and precision: ``{name: [low, high] or None}``."""
    from sct_drake.experiments.statistics import wilson_interval

    counts = {
        "accuracy": (metrics["tp"] + metrics["tn"], metrics["trials"]),
        "recall": (metrics["tp"], metrics["failed"]),
        "precision": (metrics["tp"], metrics["predicted_fail"]),
    }
    intervals = {}
    for name, (k, n) in counts.items():
        interval = wilson_interval(k, n)
        intervals[name] = None if interval is None else [round(interval[0], 4), round(interval[1], 4)]
    return intervals


def kinematic_rows(rows: Iterable[dict]) -> list[dict]:
    """The rows with the kinematic-only predictor's verdict as ``predicted_fail`` (rows of a CSV
    recorded before it existed are left out)."""
    return [dict(row, predicted_fail=row["kinematic_predicted_fail"]) for row in rows if str(row.get("kinematic_predicted_fail", "")).strip()]


def agreement(rows_a: Iterable[dict], rows_b: Iterable[dict], column: str = "failed") -> dict:
    """How often two sweeps of the same trials agree on ``column`` (the ground truth by default):
    ``{trials, agree, share, a_only, b_only}`` over the trial ids both hold (``a_only``: true in a only)."""
    a = {row["trial_id"]: parse_bool(row.get(column)) for row in rows_a}
    b = {row["trial_id"]: parse_bool(row.get(column)) for row in rows_b}
    common = sorted(set(a) & set(b))
    agree = sum(a[k] == b[k] for k in common)
    return {
        "trials": len(common),
        "agree": agree,
        "share": _ratio(agree, len(common)),
        "a_only": sum(bool(a[k]) and not b[k] for k in common),
        "b_only": sum(bool(b[k]) and not a[k] for k in common),
    }


def valid_rows(rows: Iterable[dict]) -> list[dict]:
    """The rows that are trials of the metrics: all but those whose ``valid`` column is false
    (a trial that found no start configuration: no SCT was activated, nothing was predicted)."""
    kept = []
    for row in rows:
        try:
            valid = parse_bool(row.get("valid", True))
        except ValueError:
            valid = True
        if valid is not False:
            kept.append(row)
    return kept


def _group_key(experiment: str) -> str:
    return "cell_x" if experiment == "drawer-v" else "start"


#: The time a trial came to rest, which ``trial.run_trial`` adds to its ground-truth reason
#: (:func:`at_rest_note`), as the metrics find it.
_AT_REST = re.compile(r" \(at rest from [0-9.]+ s\)")


def at_rest_note(at_rest_s: float) -> str:
    """The note a ground-truth reason ends with when the trial came to rest at ``at_rest_s``."""
    return f" (at rest from {at_rest_s:.1f} s)"


def reason_kind(reason: str) -> str:
    """A reason as the metrics count it: without the time at which the trial came to rest (one
    count per reason, not one per time)."""
    return _AT_REST.sub(" (came to rest)", reason)


def metrics_report(experiment: str, rows: Sequence[dict]) -> dict:
    """:func:`compute_metrics` plus per-group metrics, mean timings, reasons and the paper's values."""
    report = compute_metrics(rows)
    key = _group_key(experiment)
    groups: dict[str, list[dict]] = {}
    for row in rows:
        groups.setdefault(str(row.get(key, "")), []).append(row)
    report["groups"] = {"by": key, "metrics": {name: compute_metrics(g) for name, g in sorted(groups.items())}}
    timing = {}
    for field in ("time_prediction_s", "time_simulation_s"):
        values = [v for v in (parse_float(row.get(field)) for row in rows) if v is not None]
        if values:
            timing[field] = {"mean": sum(values) / len(values), "max": max(values), "n": len(values)}
    report["timing_s"] = timing
    for field in ("prediction_reason", "ground_truth_reason"):
        counts = Counter(reason_kind(str(row.get(field) or "")) for row in rows)
        counts.pop("", None)
        report[f"{field}s"] = dict(counts.most_common())
    report["paper"] = PAPER_TABLE_I.get(experiment)
    return report


def format_ratio(x) -> str:
    """A metric with two decimals; ``-`` for ``None`` (a zero denominator)."""
    return "-" if x is None else f"{x:.2f}"


def format_metrics(experiment: str, report: dict) -> str:
    """A small table: ours beside Table I of the paper."""
    fmt = format_ratio
    paper = PAPER_TABLE_I[experiment]
    lines = [
        "Table I: effectiveness of the infeasibility prediction (positive = predicted to fail)",
        f"{'':<30}{'trials(failed)':<16}{'accuracy':>9}{'recall':>9}{'precision':>10}",
        f"{'ours (' + experiment + ')':<30}{str(report['trials']) + '(' + str(report['failed']) + ')':<16}"
        f"{fmt(report['accuracy']):>9}{fmt(report['recall']):>9}{fmt(report['precision']):>10}",
        f"{'paper: ' + paper['label']:<30}{str(paper['trials']) + '(' + str(paper['failed']) + ')':<16}"
        f"{fmt(paper['accuracy']):>9}{fmt(paper['recall']):>9}{fmt(paper['precision']):>10}",
        f"confusion: TP {report['tp']}  FP {report['fp']}  TN {report['tn']}  FN {report['fn']}; failure share {fmt(report['failure_share'])}",
    ]
    intervals = report.get("intervals")
    if intervals:
        shown = lambda i: "-" if i is None else f"[{i[0]:.3f}, {i[1]:.3f}]"  # noqa: E731
        lines.append("95 % Wilson intervals: " + ", ".join(f"{name} {shown(intervals[name])}" for name in ("accuracy", "recall", "precision")))
    kinematic = report.get("kinematic")
    if kinematic and kinematic.get("trials"):
        lines.append(
            f"kinematic-only predictor: accuracy {fmt(kinematic['accuracy'])} recall {fmt(kinematic['recall'])} "
            f"precision {fmt(kinematic['precision'])} (TP {kinematic['tp']} FP {kinematic['fp']} TN {kinematic['tn']} FN {kinematic['fn']})"
        )
    if report.get("mismatch") and report["mismatch"]["level"] != "none" or report.get("driver", "automaton") != "automaton":
        lines.append(f"ground truth: mismatch {report['mismatch']['level']}, driver {report.get('driver', 'automaton')}")
    if report.get("invalid"):
        lines.append(f"not counted: {report['invalid']} trials without a start configuration (valid = False)")
    if report.get("errors"):
        lines.append(f"not recorded: {len(report['errors'])} trials raised (a rerun retries them)")
    groups = report.get("groups", {})
    if len(groups.get("metrics", {})) > 1:
        for name, m in groups["metrics"].items():
            lines.append(
                f"  {groups['by']} = {name or '-'}: {m['trials']}({m['failed']}) accuracy {fmt(m['accuracy'])} "
                f"recall {fmt(m['recall'])} precision {fmt(m['precision'])}"
            )
    for field, label in (("time_prediction_s", "prediction (A1-A2)"), ("time_simulation_s", "simulation")):
        t = report.get("timing_s", {}).get(field)
        if t:
            lines.append(f"mean time, {label}: {t['mean']:.2f} s (max {t['max']:.2f} s)")
    return "\n".join(lines)
