"""The single-type ablation's figure (``study_ablation.png``), and every figure and table of a
written report drawn again (:func:`figures_from`). The ablation's figure: per impairment type at its moderate
value, the success of each condition on the feasible and on the infeasible starts, with 95%
Wilson intervals, beside the unimpaired level; titled with the type that costs the user without
shared control the most and what shared control gives back there."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sct_drake.experiments.study.stats import CONDITION_LABELS, CONDITION_ORDER, write_figures
from sct_drake.experiments.study.tables import ablation_levels, markdown_tables

ABLATION_PNG = "study_ablation.png"


def write_ablation_figure(report: dict, out_dir: Path) -> list[str]:
    """The figure in ``out_dir``; nothing when the report has no ablation level."""
    types = ablation_levels(report)
    if not types:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    levels = (["none"] if "none" in report["levels"] else []) + types
    width = 0.8 / len(CONDITION_ORDER)
    x = np.arange(len(levels))
    figure, axes = plt.subplots(2, 1, figsize=(11, 7.5), sharex=True, layout="constrained")
    for axis, start_type in zip(axes, ("feasible", "infeasible")):
        cells = report["cells"][start_type]
        for i, condition in enumerate(CONDITION_ORDER):
            rates = np.array([cells[level][condition]["success"] for level in levels])
            low = np.array([cells[level][condition]["success_ci"][0] for level in levels])
            high = np.array([cells[level][condition]["success_ci"][1] for level in levels])
            at = x + (i - (len(CONDITION_ORDER) - 1) / 2) * width
            axis.bar(at, rates, width, color=f"C{i}", label=CONDITION_LABELS[condition])
            axis.errorbar(at, rates, yerr=[rates - low, high - rates], fmt="none", ecolor="black", capsize=2)
        n = cells[levels[0]][CONDITION_ORDER[0]]["n"]
        axis.set_ylabel(f"success, {start_type} starts\n(n = {n} per bar, 95% Wilson CI)")
        axis.set_ylim(0, 1.02)
    axes[1].set_xticks(x, [level.replace("_moderate", "") for level in levels])
    axes[1].set_xlabel("impairment type alone, at its moderate value (none: unimpaired)")
    handles, _ = axes[0].get_legend_handles_labels()
    figure.legend(handles=handles, fontsize=8, ncols=4, loc="outside lower center")
    feasible = report["cells"]["feasible"]
    worst = min(types, key=lambda level: feasible[level]["default_only"]["success"])
    gain = feasible[worst]["full"]["success"] - feasible[worst]["default_only"]["success"]
    figure.suptitle(
        f"Single-type ablation: {worst.replace('_moderate', '')} alone costs the user without shared control the most "
        f"({feasible[worst]['default_only']['success']:.0%} on feasible starts); the full framework gives back {gain:+.0%} there",
        fontsize=9,
    )
    path = Path(out_dir) / ABLATION_PNG
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return [str(path)]


def figures_from(metrics_path, out_dir) -> list[str]:
    """The study's figures drawn again from a written report (``study_metrics.json``, no trial
    runs) into ``out_dir``, and its Markdown tables (``study_tables.md``); ``OptionError`` naming the file if it is not one."""
    import json

    from sct_drake.errors import OptionError

    path = Path(metrics_path)
    try:
        report = json.loads(path.read_text())
        report["cells"]["feasible"], report["trials"]
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise OptionError(f"--figures-from {path}: not a study report ({getattr(error, 'strerror', None) or error})") from None
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tables = out / "study_tables.md"
    tables.write_text(markdown_tables(report))
    figures = [path for start_type in report["cells"] for path in write_figures(report, out, start_type)]
    return figures + write_ablation_figure(report, out) + [str(tables)]
