"""The figures of a sweep (Fig. 8, Fig. 9), drawn from the trial log's rows.

Plots (matplotlib, the ``plots`` extra; drawn with the Agg canvas, pyplot is never imported):
drawer-v -> ``OUT/fig8_heatmaps.png``: A, the ground-truth success rate (%) per (y, z) cell
aggregated over x, with its trial count ``n =``; B, the share of correct predictions (%) per
cell, with its FP and FN counts; white cells had no trials. mug -> ``OUT/fig9_mug.png``: the
activation offsets as 2-D projections (small multiples, one row per start configuration), marker
= prediction (``o`` predicted success, ``x`` predicted failure), colour = ground truth (green
success, red failure), failure the positive class. Each figure's title states its takeaway.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable, Sequence

from sct_drake.experiments.table1.metrics import compute_metrics, format_ratio
from sct_drake.experiments.table1.trial_log import parse_bool, parse_float

PLOT_NAMES = {"drawer-v": "fig8_heatmaps.png", "mug": "fig9_mug.png"}


def _figure(width: float, height: float, ncols: int, projection: str | None = None):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(1, ncols, i + 1, projection=projection) for i in range(ncols)]
    return fig, axes


def write_plots(
    experiment: str, rows: Sequence[dict], out_dir: Path, log: Callable[[str], None] | None = None, *, name: str | None = None
) -> list[str]:
    """The experiment's figure in ``out_dir`` (named ``name``, default :data:`PLOT_NAMES`); ``[]``
    (and a log line) without matplotlib. The
    figure is drawn into a hidden file beside it and renamed into place, so an error while drawing
    or writing it (``OSError`` on a full disk) leaves no cut-off figure behind."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        if log:
            log("matplotlib is not installed: no plots (pip install 'sct-drake[plots]')")
        return []
    path = Path(out_dir) / (name or PLOT_NAMES[experiment])
    partial = path.with_name(f".{path.stem}.partial{path.suffix}")  # drawn here, then renamed: never a cut-off figure
    try:
        (plot_fig8 if experiment == "drawer-v" else plot_fig9)(rows, partial)
        os.replace(partial, path)
    except BaseException:
        try:
            partial.unlink(missing_ok=True)
        except OSError:
            pass
        raise
    return [str(path)]


def _grid_key(value) -> float | None:
    x = parse_float(value)
    return None if x is None else round(x, 6)


def _share(value) -> str:
    return "-" if value is None else f"{100.0 * value:.0f}%"


def plot_fig8(rows: Sequence[dict], path: Path) -> Path:
    """Fig. 8-like heatmaps over the (y, z) cells, aggregated over x: A the ground-truth success
    share per cell, B the share of correct predictions, each cell with its trial count ``n =``
    (and in B its false positives and negatives); white cells had no trials."""
    import numpy as np
    from matplotlib.patches import Patch

    cells: dict[tuple, list[dict]] = {}
    for row in rows:
        y, z = _grid_key(row.get("cell_y")), _grid_key(row.get("cell_z"))
        if y is None or z is None:
            continue
        cells.setdefault((y, z), []).append(row)
    ys = sorted({y for y, _ in cells})
    zs = sorted({z for _, z in cells})
    success = np.full((len(zs), len(ys)), np.nan)
    correct = np.full((len(zs), len(ys)), np.nan)
    labels = {}
    for (y, z), group in cells.items():
        i, j = zs.index(z), ys.index(y)
        m = compute_metrics(group)
        success[i, j] = 100.0 * (1.0 - m["failure_share"])
        correct[i, j] = 100.0 * m["accuracy"]
        labels[i, j] = (m["trials"], m["fp"], m["fn"])
    xs = sorted({x for x in (_grid_key(row.get("cell_x")) for row in rows) if x is not None})
    fig, (left, right) = _figure(max(9.0, 1.25 * len(ys) * 2 + 3), max(4.6, 0.7 * len(zs) + 2.6), 2)
    for ax, data, title, cmap, meaning in (
        (left, success, "A. ground truth: the task succeeded", "RdYlGn", "trials in the cell that succeeded (%)"),
        (right, correct, "B. the prediction (A1-A2) matched the outcome", "viridis", "trials whose prediction was right (%)"),
    ):
        image = ax.imshow(data, origin="lower", cmap=cmap, vmin=0, vmax=100, aspect="auto")
        fig.colorbar(image, ax=ax, shrink=0.9).set_label(meaning, fontsize=8)
        ax.set_xticks(range(len(ys)), [f"{y:.2f}" for y in ys])
        ax.set_yticks(range(len(zs)), [f"{z:.2f}" for z in zs])
        ax.set_xlabel("bar y (m)")
        ax.set_ylabel("bar z (m)")
        ax.set_title(title, fontsize=10)
    for (i, j), (n, fp, fn) in labels.items():
        left.text(
            j,
            i,
            f"{success[i, j]:.0f}%\nn = {n}",
            ha="center",
            va="center",
            fontsize=7.5,
            color="white" if not 15 <= success[i, j] <= 85 else "black",
        )
        right.text(
            j,
            i,
            f"{correct[i, j]:.0f}%\nn = {n}\nFP {fp}, FN {fn}",
            ha="center",
            va="center",
            fontsize=6.5,
            color="white" if correct[i, j] < 60 else "black",
        )
    m = compute_metrics(rows)
    agg = ", ".join(f"{x:g}" for x in xs) if xs else "-"
    scenarios = ", ".join(sorted({str(row.get("scenario")) for row in rows if row.get("scenario")})) or "drawer_v"
    spread = np.nanmin(success) if np.isfinite(success).any() else float("nan"), np.nanmax(success) if np.isfinite(success).any() else float("nan")
    fig.suptitle(
        f"The prediction matched the outcome in {_share(m['accuracy'])} of {m['trials']} trials, in cells where the task "
        f"succeeded in {spread[0]:.0f}-{spread[1]:.0f}% of them\n"
        f"Drawer-V sweep on {scenarios}: {m['trials']} trials ({m['failed']} failed), aggregated over x = {agg} m; recall {format_ratio(m['recall'])}, "
        f"precision {format_ratio(m['precision'])} (failure is the positive class: FP a success predicted to fail, FN a failure "
        "predicted to succeed)",
        fontsize=9,
    )
    white = Patch(
        facecolor="white", edgecolor="0.4", label="white: no trials, the arm reaches no activation pose for the bar there, so the sweep ran none"
    )
    fig.legend(handles=[white], loc="outside lower center", fontsize=8, frameon=False)
    fig.savefig(path, dpi=120)
    return path


#: The four outcomes of a mug trial (ground truth, prediction), failure the positive class:
#: (label, marker, colour).
FIG9_CLASSES = {
    (True, True): ("failed, predicted to fail (TP)", "x", "tab:red"),
    (True, False): ("failed, predicted to succeed (FN: a missed failure)", "o", "tab:red"),
    (False, True): ("succeeded, predicted to fail (FP: a false alarm)", "x", "tab:green"),
    (False, False): ("succeeded, predicted to succeed (TN)", "o", "tab:green"),
}


def plot_fig9(rows: Sequence[dict], path: Path) -> Path:
    """Fig. 9-like scatter of the activation offsets, as small multiples of 2-D projections (one row
    per start configuration; dx-dy, dx-dz, dy-dz when the offsets vary along all three axes, else
    the two along which they vary most): marker = prediction (``x`` predicted failure, ``o``
    predicted success), colour = ground truth (red failure, green success). Points that coincide
    are spread sideways a little so that none hides another."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    names = ("dx", "dy", "dz")
    offsets = np.array(
        [[np.nan if parse_float(row.get(f"activation_{n}")) is None else parse_float(row.get(f"activation_{n}")) for n in names] for row in rows],
        dtype=float,
    ).reshape(len(rows), 3)
    spread = np.nan_to_num(np.nanstd(np.where(np.isnan(offsets).all(axis=0), 0.0, offsets), axis=0), nan=0.0) if len(rows) else np.zeros(3)
    if (spread > 1e-9).sum() == 3:
        pairs = [(0, 1), (0, 2), (1, 2)]
    elif (~np.isnan(offsets).all(axis=0)).sum() >= 2:
        pairs = [tuple(sorted(np.argsort(-spread, kind="stable")[:2]))]
    else:
        pairs = []
    points = np.nan_to_num(offsets) * 100.0  # cm
    if not pairs:  # no offsets recorded: the trials in order
        points = np.column_stack([np.arange(len(rows), dtype=float), np.zeros(len(rows)), np.zeros(len(rows))])
        pairs = [(0, 1)]
    axis_label = (
        (lambda i: f"activation offset {names[i]} (cm)") if offsets.size and not np.isnan(offsets).all() else (lambda i: ["trial", "", ""][i])
    )
    starts = sorted({str(row.get("start", "") or "-") for row in rows})
    fig = Figure(figsize=(3.6 * len(pairs) + 0.6, 3.6 * len(starts) + 1.6), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.subplots(len(starts), len(pairs), squeeze=False)
    for axes, start in zip(grid, starts):
        index = [k for k, row in enumerate(rows) if str(row.get("start", "") or "-") == start]
        m = compute_metrics([rows[k] for k in index])
        for ax, (a, b) in zip(axes, pairs):
            delta = 0.04 * (float(np.ptp(points[index, a])) or 1.0) if index else 0.0
            groups: dict[tuple, list[int]] = {}
            for k in index:
                groups.setdefault((round(points[k, a], 6), round(points[k, b], 6)), []).append(k)
            for members in groups.values():
                for j, k in enumerate(members):
                    label, marker, color = FIG9_CLASSES[(bool(parse_bool(rows[k].get("failed"))), bool(parse_bool(rows[k].get("predicted_fail"))))]
                    x = points[k, a] + (j - (len(members) - 1) / 2) * delta
                    if marker == "x":
                        ax.scatter(x, points[k, b], marker="x", s=55, color=color, linewidths=1.8)
                    else:
                        ax.scatter(x, points[k, b], marker="o", s=55, facecolors="none", edgecolors=color, linewidths=1.8)
            ax.set_xlabel(axis_label(a), fontsize=8)
            ax.set_ylabel(axis_label(b), fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(True, alpha=0.3)
            ax.set_aspect("equal", adjustable="datalim")
        axes[0].set_title(
            f"start '{start}': {m['trials']} trials, {m['failed']} failed; accuracy {format_ratio(m['accuracy'])}, "
            f"recall {format_ratio(m['recall'])}, precision {format_ratio(m['precision'])}",
            fontsize=8,
            loc="left",
        )
    counts = {key: 0 for key in FIG9_CLASSES}
    for row in rows:
        counts[(bool(parse_bool(row.get("failed"))), bool(parse_bool(row.get("predicted_fail"))))] += 1
    handles = [
        Line2D([], [], ls="", marker=marker, mfc="none" if marker == "o" else color, mec=color, color=color, label=f"{label}: {counts[key]}")
        for key, (label, marker, color) in FIG9_CLASSES.items()
    ]
    fig.legend(handles=handles, loc="outside lower center", ncols=2, fontsize=8, title="failure is the positive class", title_fontsize=8)
    m = compute_metrics(rows)
    tp, fn, fp = counts[(True, True)], counts[(True, False)], counts[(False, True)]
    fig.suptitle(
        f"A1-A2 flagged {tp} of the {tp + fn} failed activations and raised {fp} false alarm{'' if fp == 1 else 's'} in {m['trials']} trials\n"
        f"Mug sweep on {', '.join(sorted({str(row.get('scenario')) for row in rows if row.get('scenario')})) or 'mug_table'}: where the hand was when the task was asked for (offset from the nominal activation pose), "
        "colour = what happened, marker = what A1-A2 predicted",
        fontsize=9,
    )
    fig.savefig(path, dpi=120)
    return path
