"""Table I per mismatch level from finished sweeps (experiments.table1.mismatch_table)."""

import json

import pytest

from sct_drake.experiments.table1.metrics import compute_metrics, metric_intervals
from sct_drake.experiments.table1.mismatch_table import level_rows, main, markdown_table, plot_levels


def _sweep(folder, layered, kinematic, driver="automaton"):
    """A sweep folder whose metrics.json holds the counts (tp, fp, tn, fn) of both predictors."""

    def metrics(counts):
        rows = []
        for (predicted, failed), n in zip(((True, True), (True, False), (False, False), (False, True)), counts):
            rows += [{"predicted_fail": predicted, "failed": failed}] * n
        return compute_metrics(rows)

    report = metrics(layered)
    report["intervals"] = metric_intervals(report)
    report["kinematic"] = dict(metrics(kinematic), intervals=metric_intervals(metrics(kinematic)))
    report["driver"] = driver
    folder.mkdir()
    (folder / "metrics.json").write_text(json.dumps(report))
    return folder


def test_rows_hold_both_predictors_per_level_with_their_intervals(tmp_path):
    folders = {"none": _sweep(tmp_path / "a", (10, 1, 8, 1), (9, 3, 6, 2)), "severe": _sweep(tmp_path / "b", (8, 2, 7, 3), (7, 4, 5, 4))}
    rows = level_rows(folders)
    assert [(r["level"], r["predictor"]) for r in rows] == [
        ("none", "layered"),
        ("none", "kinematic"),
        ("severe", "layered"),
        ("severe", "kinematic"),
    ]
    assert rows[1]["tp"] == 9 and rows[1]["precision"] == pytest.approx(9 / 12)
    low, high = rows[3]["intervals"]["recall"]
    assert low < rows[3]["recall"] < high
    table = markdown_table(rows)
    assert "| none | layered | 20 (11) | 10 / 1 / 8 / 1 |" in table and "paper: Real robot (Mug)" in table


def test_the_figure_is_written(tmp_path):
    rows = level_rows({"none": _sweep(tmp_path / "a", (10, 1, 8, 1), (9, 3, 6, 2))})
    path = plot_levels(rows, tmp_path / "levels.png")
    assert path.stat().st_size > 1000 and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_folder_without_the_added_fields_or_a_bad_argument_is_refused(tmp_path, capsys):
    old = tmp_path / "old"
    old.mkdir()
    (old / "metrics.json").write_text(json.dumps({"trials": 1}))
    with pytest.raises(SystemExit, match="without 'kinematic'"):
        level_rows({"none": old})
    with pytest.raises(SystemExit) as exit_:
        main(["nofolder"])
    assert exit_.value.code == 2 and "not LEVEL=DIR" in capsys.readouterr().err
