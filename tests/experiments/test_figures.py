"""The sweep's and the study's figures read at a glance: Fig. 8's panels lettered in order with
their counts as ``n =``, the colour bars' meaning and the white cells explained; Fig. 9 as 2-D
projections whose legend says failure is the positive class; every figure titled with its
takeaway; the study's success figure says why each condition lies where it does. All drawn from
the committed CSVs and report, as ``--figure-from`` / ``--figures-from`` do."""

import csv
import json
from pathlib import Path

import pytest

from sct_drake.apps.sweep_command import figure_from
from sct_drake.errors import OptionError
from sct_drake.experiments.study import stats
from sct_drake.experiments.study.ablation_figure import figures_from
from sct_drake.experiments.table1 import figures
from sct_drake.experiments.table1.metrics import valid_rows

pytest.importorskip("matplotlib")
FIGURES = Path(__file__).resolve().parent.parent.parent / "diagrams" / "figures"


def _rows(name: str) -> list[dict]:
    with (FIGURES / name).open(newline="") as file:
        return valid_rows(list(csv.DictReader(file)))


@pytest.fixture
def drawn(monkeypatch):
    """The matplotlib figures saved while the test runs (their PNGs written as usual)."""
    from matplotlib.figure import Figure

    saved = []
    original = Figure.savefig

    def keep(self, *args, **kwargs):
        saved.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    return saved


def _texts(figure) -> list[str]:
    return [text.get_text() for ax in figure.axes for text in ax.texts]


def test_fig8_panels_are_lettered_in_order_with_counts_as_n_and_the_colour_bars_and_white_cells_explained(tmp_path, drawn):
    figures.plot_fig8(_rows("drawer_v_trials.csv"), tmp_path / "fig8.png")
    figure = drawn[-1]
    panels = [ax for ax in figure.axes if ax.get_title()]
    assert [ax.get_title()[:2] for ax in panels] == ["A.", "B."]
    cells = _texts(figure)
    assert cells and all("n = " in text for text in cells) and any("FP " in text for text in cells)
    colour_bars = [ax for ax in figure.axes if not ax.get_title()]
    assert len(colour_bars) == 2 and all("(%)" in ax.get_ylabel() for ax in colour_bars)
    assert any("white: no trials" in text.get_text() for legend in figure.legends for text in legend.get_texts())
    assert figure.get_suptitle().startswith("The prediction matched the outcome in 98% of 400 trials")


def test_fig9_is_small_multiples_of_2d_projections_and_its_legend_says_failure_is_the_positive_class(tmp_path, drawn):
    rows = _rows("mug_trials.csv")
    figures.plot_fig9(rows, tmp_path / "fig9.png")
    figure = drawn[-1]
    assert len(figure.axes) == 3 and all(ax.name == "rectilinear" for ax in figure.axes)  # dx-dy, dx-dz, dy-dz
    legend = figure.legends[0]
    assert legend.get_title().get_text() == "failure is the positive class"
    labels = [text.get_text() for text in legend.get_texts()]
    failed = sum(row["failed"] == "True" for row in rows)
    assert any(label.startswith("failed, predicted to fail (TP)") for label in labels)
    assert sum(int(label.rsplit(": ", 1)[1]) for label in labels) == len(rows)
    assert figure.get_suptitle().startswith(f"A1-A2 flagged {failed} of the {failed} failed activations")


def test_the_study_figures_say_their_takeaway_and_why_each_condition_lies_where_it_does(tmp_path, drawn):
    report = json.loads((FIGURES / "study_metrics.json").read_text())
    for start_type in ("feasible", "infeasible"):
        written = stats.write_figures(report, tmp_path, start_type)
        success, times = drawn[-2:]
        suffix = "" if start_type == "feasible" else "_infeasible"
        assert [Path(path).name for path in written] == [f"study_success{suffix}.png", f"study_time{suffix}.png"]
        title = success.get_suptitle()
        assert title.startswith(f"{start_type.capitalize()} starts. Under severe impairment") and "succeeds most" in title
        assert "main failure reason (share of the failures): (a)" in title  # why each condition lies where it does
        assert "refused: A1-A2 predicted the task infeasible" in success.axes[0].get_xlabel()
        assert "wastes the least time on failing trials" in times.get_suptitle()


def test_figure_from_draws_from_a_committed_trial_log_and_refuses_another_experiments(tmp_path):
    written = figure_from("mug", str(FIGURES / "mug_trials.csv"), str(tmp_path / "nine.png"))
    assert written == str(tmp_path / "nine.png") and (tmp_path / "nine.png").read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(OptionError, match="not a mug trial log"):
        figure_from("mug", str(FIGURES / "drawer_v_trials.csv"), str(tmp_path))
    with pytest.raises(OptionError, match="cannot read it"):
        figure_from("mug", str(tmp_path / "missing.csv"), str(tmp_path))
    with pytest.raises(OptionError, match="not a study report"):
        figures_from(FIGURES / "mug_trials.csv", tmp_path)


def test_the_study_tables_hold_a_row_per_level_and_condition_with_the_reports_own_numbers(tmp_path):
    from sct_drake.experiments.study.tables import ablation_levels, combined_levels, markdown_tables

    report = json.loads((FIGURES / "study_metrics.json").read_text())
    text = markdown_tables(report)
    levels = combined_levels(report)
    rows = [
        line
        for line in text.splitlines()
        if line.startswith("| ") and not line.startswith("| level") and not line.startswith("| impairment") and " - " not in line.split("|")[2]
    ]
    assert len(rows) == 2 * 4 * len(levels) + len(ablation_levels(report))
    cell = report["cells"]["infeasible"][levels[-1]]["fallback"]
    assert f"| {levels[-1]} | (d) | {cell['n']} | {cell['successes']} = {cell['success']:.2f} " in text
    pair = report["pairs"]["feasible"][levels[-1]]["default_only - full"]
    assert f"| {levels[-1]} | (a) - (c) | {pair['diff']:+.2f} | [{pair['diff_ci'][0]:+.2f}, {pair['diff_ci'][1]:+.2f}] |" in text
    written = figures_from(FIGURES / "study_metrics.json", tmp_path)
    assert (tmp_path / "study_tables.md").read_text() == text and str(tmp_path / "study_tables.md") in written


def test_the_ablation_figure_names_the_type_that_costs_the_unassisted_user_most_and_leaves_the_main_figures_alone(tmp_path, drawn):
    import copy

    from sct_drake.experiments.study.ablation_figure import write_ablation_figure

    report = json.loads((FIGURES / "study_metrics.json").read_text())
    report["levels"] = [level for level in report["levels"] if "_" not in level]  # the combined levels alone
    assert write_ablation_figure(report, tmp_path) == []
    # Two ablation types made from the report's own cells: 'delay' as hard as the severe level, 'tremor' as the unimpaired one.
    for start_type in ("feasible", "infeasible"):
        report["cells"][start_type]["tremor_moderate"] = copy.deepcopy(report["cells"][start_type]["none"])
        report["cells"][start_type]["delay_moderate"] = copy.deepcopy(report["cells"][start_type]["severe"])
    report["levels"] = [*report["levels"], "tremor_moderate", "delay_moderate"]
    [path] = write_ablation_figure(report, tmp_path)
    figure = drawn[-1]
    severe = report["cells"]["feasible"]["severe"]
    assert figure.get_suptitle().startswith(
        f"Single-type ablation: delay alone costs the user without shared control the most ({severe['default_only']['success']:.0%}"
    )
    assert [label.get_text() for label in figure.axes[1].get_xticklabels()] == ["none", "tremor", "delay"]
    stats.write_figures(report, tmp_path, "feasible")
    assert [label.get_text() for label in drawn[-2].axes[0].get_xticklabels()] == [
        level for level in ("none", "moderate", "severe") if level in report["levels"]
    ]
