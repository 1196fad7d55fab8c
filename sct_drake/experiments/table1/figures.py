"""The figures of a sweep (Fig. 8, Fig. 9), drawn from the trial log's rows.

Plots (matplotlib, the ``plots`` extra; drawn with the Agg canvas, pyplot is never imported):
drawer-v -> ``OUT/fig8_heatmaps.png``: left, the ground-truth success rate (%) per (y, z) cell
aggregated over x, with the trial count in each box; right, the share of correct predictions
(%) per cell, annotated with its FP and FN counts. mug -> ``OUT/fig9_mug.png``: the activation
offsets (the two axes along which they vary most), marker = prediction (``o`` predicted success,
``x`` predicted failure), colour = ground truth (green success, red failure), one panel per start
configuration.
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


def write_plots(experiment: str, rows: Sequence[dict], out_dir: Path, log: Callable[[str], None] | None = None) -> list[str]:
    """The experiment's figure in ``out_dir``; ``[]`` (and a log line) without matplotlib. The
    figure is drawn into a hidden file beside it and renamed into place, so an error while drawing
    or writing it (``OSError`` on a full disk) leaves no cut-off figure behind."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        if log:
            log("matplotlib is not installed: no plots (pip install 'sct-drake[plots]')")
        return []
    path = Path(out_dir) / PLOT_NAMES[experiment]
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


def plot_fig8(rows: Sequence[dict], path: Path) -> Path:
    """Fig. 8-like heatmaps over the (y, z) cells, aggregated over x."""
    import numpy as np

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
    fig, (left, right) = _figure(max(8.0, 1.1 * len(ys) * 2 + 3), max(4.0, 0.55 * len(zs) + 2), 2)
    for ax, data, title, cmap in (
        (left, success, "A. ground truth: task success (%)", "RdYlGn"),
        (right, correct, "C. prediction correct (%)", "viridis"),
    ):
        image = ax.imshow(data, origin="lower", cmap=cmap, vmin=0, vmax=100, aspect="auto")
        fig.colorbar(image, ax=ax, shrink=0.9)
        ax.set_xticks(range(len(ys)), [f"{y:.2f}" for y in ys])
        ax.set_yticks(range(len(zs)), [f"{z:.2f}" for z in zs])
        ax.set_xlabel("bar y (m)")
        ax.set_ylabel("bar z (m)")
        ax.set_title(title)
    for (i, j), (n, fp, fn) in labels.items():
        left.text(j, i, str(n), ha="center", va="center", fontsize=8, color="white" if not 15 <= success[i, j] <= 85 else "black")
        right.text(
            j, i, f"{correct[i, j]:.0f}\nFP{fp} FN{fn}", ha="center", va="center", fontsize=6.5, color="white" if correct[i, j] < 60 else "black"
        )
    m = compute_metrics(rows)
    agg = ", ".join(f"{x:g}" for x in xs) if xs else "-"
    fig.suptitle(
        f"Drawer-V sweep: {m['trials']} trials ({m['failed']} failed), aggregated over x = {agg} m; "
        f"accuracy {format_ratio(m['accuracy'])} recall {format_ratio(m['recall'])} "
        f"precision {format_ratio(m['precision'])}",
        fontsize=9,
    )
    fig.savefig(path, dpi=120)
    return path


def plot_fig9(rows: Sequence[dict], path: Path) -> Path:
    """Fig. 9-like scatter: activation offsets, marker = prediction, colour = ground truth.

    A 3D scatter when the offsets vary along all three axes, otherwise a 2D one over the two axes
    along which they vary most. Points that coincide are spread sideways a little so that none
    hides another.
    """
    import numpy as np
    from matplotlib.lines import Line2D

    names = ("dx", "dy", "dz")
    offsets = np.array(
        [[np.nan if parse_float(row.get(f"activation_{n}")) is None else parse_float(row.get(f"activation_{n}")) for n in names] for row in rows],
        dtype=float,
    ).reshape(len(rows), 3)
    spread = np.nan_to_num(np.nanstd(np.where(np.isnan(offsets).all(axis=0), 0.0, offsets), axis=0), nan=0.0) if len(rows) else np.zeros(3)
    if (spread > 1e-9).sum() == 3:
        axes_used = [0, 1, 2]
    elif (~np.isnan(offsets).all(axis=0)).sum() >= 2:
        axes_used = sorted(np.argsort(-spread, kind="stable")[:2])
    else:
        axes_used = []
    if axes_used:
        points = np.nan_to_num(offsets[:, axes_used]) * 100.0  # cm
        labels = [f"activation offset {names[i]} (cm)" for i in axes_used]
    else:  # no offsets recorded: the trials in order
        points = np.column_stack([np.arange(len(rows), dtype=float), np.zeros(len(rows))])
        labels = ["trial", ""]
    three_d = points.shape[1] == 3
    starts = sorted({str(row.get("start", "") or "-") for row in rows})
    fig, axes = _figure(4.8 * len(starts) + 0.8, 4.8, len(starts), projection="3d" if three_d else None)
    delta = 0.04 * (float(np.ptp(points[:, 0])) or 1.0) if len(rows) else 0.0
    for ax, start in zip(axes, starts):
        index = [k for k, row in enumerate(rows) if str(row.get("start", "") or "-") == start]
        groups: dict[tuple, list[int]] = {}
        for k in index:
            groups.setdefault(tuple(np.round(points[k], 6)), []).append(k)
        for members in groups.values():
            for j, k in enumerate(members):
                p = points[k].copy()
                p[0] += (j - (len(members) - 1) / 2) * delta
                failed = parse_bool(rows[k].get("failed"))
                predicted = parse_bool(rows[k].get("predicted_fail"))
                color = "tab:red" if failed else "tab:green"
                if predicted:
                    ax.scatter(*p, marker="x", s=60, color=color, linewidths=1.8)
                else:
                    ax.scatter(*p, marker="o", s=60, facecolors="none", edgecolors=color, linewidths=1.8)
        m = compute_metrics([rows[k] for k in index])
        ax.set_title(
            f"start '{start}': {m['trials']} trials, {m['failed']} failed\n"
            f"acc {format_ratio(m['accuracy'])} recall {format_ratio(m['recall'])} "
            f"prec {format_ratio(m['precision'])}",
            fontsize=9,
        )
        ax.set_xlabel(labels[0], fontsize=8)
        ax.set_ylabel(labels[1], fontsize=8)
        if three_d:
            ax.set_zlabel(labels[2], fontsize=8)
            ax.view_init(elev=25, azim=-60)
        else:
            ax.grid(True, alpha=0.3)
            ax.set_aspect("equal", adjustable="datalim")
    handles = [
        Line2D([], [], ls="", marker="o", mfc="none", mec="tab:green", label="success, predicted success (TN)"),
        Line2D([], [], ls="", marker="o", mfc="none", mec="tab:red", label="failure, predicted success (FN)"),
        Line2D([], [], ls="", marker="x", color="tab:green", label="success, predicted failure (FP)"),
        Line2D([], [], ls="", marker="x", color="tab:red", label="failure, predicted failure (TP)"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncols=2, fontsize=8)
    fig.suptitle("Mug: ground truth (colour) vs prediction (marker) by EE activation position", fontsize=10)
    fig.savefig(path, dpi=120)
    return path
