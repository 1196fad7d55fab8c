"""Table I under model mismatch: both predictors per mismatch level, from finished sweeps.

``python -m sct_drake.experiments.table1.mismatch_table LEVEL=DIR [LEVEL=DIR ...] [--figure PNG]
[--driver DIR_A DIR_B] [--json]``: each ``DIR`` the output folder of ``sct-drake sweep drawer-v
--mismatch LEVEL`` (its ``metrics.json``, with the ``intervals`` and ``kinematic`` of the report).
Prints the table (layered and kinematic-only predictor per level, Wilson 95 % intervals, the
paper's rows beside them) and draws accuracy, recall and precision against the level
(:func:`plot_levels`). ``--driver`` compares the ground truth of two sweeps of the same trials
(e.g. the Automaton's and the simulated user's): :func:`~sct_drake.experiments.table1.metrics.agreement`.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

from sct_drake.experiments.table1.figures import _figure
from sct_drake.experiments.table1.metrics import PAPER_TABLE_I, agreement

METRICS = ("accuracy", "recall", "precision")
PREDICTORS = {"layered": "layered (kinematic + controller path)", "kinematic": "kinematic only (the paper's A1-A2)"}


def level_rows(folders: dict) -> list[dict]:
    """One row per (level, predictor) from ``{level: sweep folder}``: counts, metrics, intervals."""
    rows = []
    for level, folder in folders.items():
        path = Path(folder) / "metrics.json"
        try:
            report = json.loads(path.read_text())
        except (OSError, ValueError) as error:
            raise SystemExit(f"{path}: cannot read the sweep's metrics ({error})") from None
        if "kinematic" not in report or "intervals" not in report:
            raise SystemExit(f"{path}: a sweep report without 'kinematic' and 'intervals' (recorded before sweep --mismatch existed)")
        for predictor, metrics in (("layered", report), ("kinematic", report["kinematic"])):
            row = {"level": level, "predictor": predictor, "trials": metrics["trials"], "failed": metrics["failed"]}
            row.update({k: metrics[k] for k in ("tp", "fp", "tn", "fn")})
            row.update({k: metrics[k] for k in METRICS})
            row["intervals"] = report["intervals"] if predictor == "layered" else metrics["intervals"]
            row["driver"] = report.get("driver", "automaton")
            rows.append(row)
    return rows


def _cell(value, interval) -> str:
    if value is None:
        return "-"
    return f"{value:.3f} [{interval[0]:.3f}, {interval[1]:.3f}]" if interval else f"{value:.3f}"


def markdown_table(rows: list[dict], experiment: str = "drawer-v") -> str:
    """The rows as a Markdown table with Wilson intervals, the paper's Table I rows below."""
    lines = ["| mismatch | predictor | trials (failed) | TP / FP / TN / FN | accuracy | recall | precision |", "|---|---|---|---|---|---|---|"]
    for row in rows:
        counts = f"{row['tp']} / {row['fp']} / {row['tn']} / {row['fn']}"
        cells = " | ".join(_cell(row[k], row["intervals"][k]) for k in METRICS)
        lines.append(f"| {row['level']} | {row['predictor']} | {row['trials']} ({row['failed']}) | {counts} | {cells} |")
    for key in ("drawer-v", "mug"):
        paper = PAPER_TABLE_I[key]
        values = " | ".join(f"{paper[k]:.2f}" for k in METRICS)
        lines.append(f"| paper: {paper['label']} | kinematic | {paper['trials']} ({paper['failed']}) | - | {values} |")
    return "\n".join(lines)


def plot_levels(rows: list[dict], path: Path, title: str = "") -> Path:
    """Accuracy, recall and precision (one panel each) against the mismatch level, one line per
    predictor, Wilson 95 % intervals as error bars, the paper's simulation and real-robot values
    as dashed lines."""
    levels = list(dict.fromkeys(row["level"] for row in rows))
    lows = [row["intervals"][metric][0] for row in rows for metric in METRICS if row["intervals"][metric] is not None]
    bottom = min([0.6] + [int(low * 20) / 20 - 0.05 for low in lows])  # every interval in view, in steps of 0.05
    fig, axes = _figure(11.0, 3.6, len(METRICS))
    for ax, metric in zip(axes, METRICS):
        for offset, (predictor, label) in zip((-0.06, 0.06), PREDICTORS.items()):
            mine = {row["level"]: row for row in rows if row["predictor"] == predictor}
            points = [(i + offset, mine[level]) for i, level in enumerate(levels) if level in mine and mine[level][metric] is not None]
            xs, ys = [x for x, _ in points], [row[metric] for _, row in points]
            low = [row[metric] - row["intervals"][metric][0] for _, row in points]
            high = [row["intervals"][metric][1] - row[metric] for _, row in points]
            ax.errorbar(xs, ys, yerr=[low, high], marker="o", capsize=4, label=label)
        for key, style in (("drawer-v", "--"), ("mug", ":")):
            ax.axhline(PAPER_TABLE_I[key][metric], linestyle=style, color="grey", linewidth=1, label=f"paper: {PAPER_TABLE_I[key]['label']}")
        ax.set_xticks(range(len(levels)), levels)
        ax.set_xlim(-0.5, len(levels) - 0.5)
        ax.set_xlabel("mismatch level (ground truth's world)")
        ax.set_title(metric)
        ax.set_ylim(bottom, 1.01)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("value (95 % Wilson interval)")
    axes[-1].legend(loc="lower left", fontsize=7)
    if title:
        fig.suptitle(title)
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path


def _rows_of(folder: str) -> list[dict]:
    with open(Path(folder) / "trials.csv", newline="") as f:
        return list(csv.DictReader(f))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sct_drake.experiments.table1.mismatch_table", description=__doc__.split("\n\n")[0])
    parser.add_argument("levels", nargs="+", metavar="LEVEL=DIR", help="a mismatch level and its sweep's output folder")
    parser.add_argument("--figure", type=Path, help="write the figure here (PNG)")
    parser.add_argument("--title", default="", help="the figure's title")
    parser.add_argument("--driver", nargs=2, metavar=("DIR_A", "DIR_B"), help="agreement of the ground truths of two sweeps of the same trials")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    folders = {}
    for item in args.levels:
        level, equals, folder = item.partition("=")
        if not equals or not level or not folder:
            parser.error(f"'{item}' is not LEVEL=DIR")
        folders[level] = folder
    rows = level_rows(folders)
    result = {"rows": rows}
    if args.driver:
        a, b = (_rows_of(folder) for folder in args.driver)
        result["agreement"] = {column: agreement(a, b, column) for column in ("failed", "predicted_fail")}
    if args.figure:
        result["figure"] = str(plot_levels(rows, args.figure, args.title))
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(markdown_table(rows))
        if "agreement" in result:
            print("agreement:", json.dumps(result["agreement"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
