"""The simulated-user study: its statistics, its specs (same starts and user seeds in every
condition), resuming with a fake trial, bad input, and a small run end to end (slow)."""

import json
import math

import pytest

from sct_drake.cli import main
from sct_drake.errors import OptionError
from sct_drake.experiments.study import study
from sct_drake.experiments.study.stats import newcombe, summarize_study, wilson
from sct_drake.experiments.study.trial import CONDITIONS, freedom_left


def test_wilson_interval_matches_known_values():
    # Newcombe (1998) table I: 81/263 -> 0.2553 to 0.3662; 0/10 -> 0 to 0.2775.
    low, high = wilson(81, 263)
    assert (low, high) == (pytest.approx(0.2553, abs=1e-4), pytest.approx(0.3662, abs=1e-4))
    assert wilson(0, 10) == (0.0, pytest.approx(0.2775, abs=1e-4))
    assert wilson(0, 0) is None


def test_newcombe_difference_interval_matches_the_paper():
    # Newcombe (1998) method 10, example (a): 56/70 - 48/80 -> 0.2000, 0.0524 to 0.3339.
    result = newcombe(56, 70, 48, 80)
    assert result["difference"] == pytest.approx(0.2)
    assert result["ci95"] == [pytest.approx(0.0524, abs=1e-4), pytest.approx(0.3339, abs=1e-4)]


def _row(condition, level, success, task="mug", time_s=5.0):
    return {
        "trial_id": f"{task}{condition}{level}{success}{time_s}",
        "task": task,
        "condition": condition,
        "impairment": level,
        "success": str(success),
        "time_s": str(time_s) if success else "",
        "futile_s": "0.0" if success else "12.0",
        "effort": "3.0",
        "freedom": "0.5",
        "reason": "" if success else "stuck",
    }


def test_the_summary_has_a_cell_per_level_and_condition_and_the_two_differences():
    rows = [_row(c, "severe", s, time_s=t) for c in CONDITIONS for s, t in ((True, 4.0), (True, 6.0), (False, 0))]
    rows += [_row("full", "severe", True, time_s=8.0)]
    report = summarize_study(rows, ["none", "severe"])
    cells = report["pooled"]["cells"]["severe"]
    assert list(report["pooled"]["cells"]) == ["severe"]
    assert cells["full"]["n"] == 4 and cells["full"]["successes"] == 3 and cells["full"]["median_time_s"] == 6.0
    assert cells["default_only"]["reasons"] == {"stuck": 1} and cells["default_only"]["mean_futile_s"] == 4.0
    differences = report["pooled"]["differences"]["severe"]
    assert set(differences) == {"distance_only - full", "default_only - full"}
    assert differences["distance_only - full"]["difference"] == pytest.approx(2 / 3 - 3 / 4)
    assert report["per_task"]["mug"]["cells"]["severe"]["full"]["n"] == 4


class _Plan:
    def __init__(self, bounds):
        self.refinement = type("R", (), {"bounds": bounds})()


def test_freedom_left_is_the_width_ratio_product_on_the_templates_free_rows():
    import numpy as np

    template = np.array([[0, 0], [0, 0], [0.0, 0.1], [0, 0], [0, 0], [-3.0, 3.0]])
    refined = template.copy()
    refined[2] = [0.02, 0.07]
    refined[5] = [-1.5, 1.5]
    assert freedom_left([_Plan(refined)], template) == pytest.approx(0.25)
    assert freedom_left([], template) is None


STARTS = {"mug": [{"start": "feasible_0", "feasible": True, "q_arm": [0.0] * 8}, {"start": "infeasible_0", "feasible": False, "q_arm": [0.1] * 8}]}


def test_every_condition_and_level_meets_the_same_user_on_the_same_start():
    specs = study.study_specs(STARTS, 2, ["none", "severe"], 0, 30.0)
    assert len(specs) == 2 * 2 * 2 * 3 and len({s.trial_id for s in specs}) == len(specs)
    by_user = {}
    for spec in specs:
        by_user.setdefault((spec.start, spec.user), set()).add(spec.seed)
    assert all(len(seeds) == 1 for seeds in by_user.values())
    assert len({seeds.pop() for seeds in by_user.values()}) == 4


def _fake_trial(spec):
    return {
        "success": spec.condition == "full",
        "failed": spec.condition != "full",
        "predicted_fail": not spec.start_feasible,
        "task": spec.task,
        "condition": spec.condition,
        "impairment": spec.impairment,
        "time_s": 5.0,
        "futile_s": 0.0,
        "effort": 1.0,
        "freedom": 1.0,
        "reason": "" if spec.condition == "full" else "stuck",
    }


def test_a_rerun_runs_only_the_missing_trials_and_another_seed_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(study, "cached_starts", lambda out_dir, tasks, n, seed, log: STARTS)
    kwargs = dict(
        tasks=["mug"], starts=1, users=1, levels=["none"], out=tmp_path, trial_function=_fake_trial, progress=False, log=lambda m: None, figures=False
    )
    first = study.run_study(**kwargs)
    assert first["complete"] and first["pooled"]["cells"]["none"]["full"]["success_rate"] == 1.0
    lines = (tmp_path / "trials.csv").read_text().splitlines()
    (tmp_path / "trials.csv").write_text("\n".join(lines[:-2]) + "\n")  # two trials lost
    again = study.run_study(**kwargs)
    assert again["complete"] and again["ran"] == 2 and first["ran"] == 6
    assert json.loads((tmp_path / "study.json").read_text())["trials"] == 6
    with pytest.raises(OptionError, match="--seed"):
        study.run_study(**kwargs | {"seed": 1})


@pytest.mark.parametrize(
    "argv, message",
    [
        (["study", "--users", "0"], "--users"),
        (["study", "--starts", "-1"], "--starts"),
        (["study", "--impairment", "mild"], "invalid choice"),
        (["study", "--tasks", "cup"], "invalid choice"),
        (["study", "--time-limit", "nan"], "--time-limit"),
    ],
)
def test_bad_study_options_are_one_line_and_exit_status_2(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_an_out_that_is_a_file_is_one_line_and_exit_status_2(tmp_path, capsys):
    path = tmp_path / "file"
    path.write_text("x")
    assert main(["study", "--out", str(path)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


@pytest.mark.slow
def test_a_small_study_runs_end_to_end_with_figures(tmp_path):
    """1 task, a feasible and an infeasible start, 1 user, levels none and severe, 3 conditions:
    12 short simulations."""
    report = study.run_study(
        tasks=["mug"], starts=1, users=1, levels=["none", "severe"], out=tmp_path, time_limit_s=20.0, progress=False, log=lambda m: None
    )
    assert report["complete"] and report["trials"] == 12 and not report["errors"]
    cells = report["pooled"]["cells"]
    assert set(cells) == {"none", "severe"} and all(set(c) == set(CONDITIONS) for c in cells.values())
    for level in cells.values():
        for cell in level.values():
            assert cell["n"] == 2 and 0.0 <= cell["ci95"][0] <= cell["ci95"][1] <= 1.0
    rows = [json.loads(json.dumps(r)) for r in _csv_rows(tmp_path / "trials.csv")]
    full_infeasible = [r for r in rows if r["condition"] == "full" and r["start_feasible"] == "False"]
    assert all(r["reason"] == "refused" and float(r["futile_s"]) < 2.0 for r in full_infeasible)
    assert all(math.isfinite(float(r["effort"])) for r in rows)
    assert all((tmp_path / name).stat().st_size > 0 for name in ("study_success.png", "study_time.png", "study.json"))


def _csv_rows(path):
    import csv

    with open(path, newline="") as stream:
        return list(csv.DictReader(stream))
