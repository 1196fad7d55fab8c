"""The simulated-user study: its statistics, its specs (same starts and user seeds in every
condition), resuming with a fake trial, bad input, and a small run end to end (slow)."""

import json
import math

import pytest

from sct_drake.cli import main
from sct_drake.errors import OptionError
from sct_drake.experiments.study import study
from sct_drake.experiments.study.starts import OUTSIDE_MARGIN_M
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


def _row(condition, level, success, task="mug", time_s=5.0, start="feasible_0", feasible=True, **extra):
    return {
        "trial_id": f"{task}{start}{condition}{level}",
        "task": task,
        "start": start,
        "start_feasible": str(feasible),
        "user": "0",
        "condition": condition,
        "impairment": level,
        "success": str(success),
        "time_s": str(time_s) if success else "",
        "futile_s": "0.0" if success else "12.0",
        "intended_effort": "3.0",
        "mode_switches": "2",
        "switch_time_share": "0.1",
        "freedom": "0.5",
        "reason": "" if success else "gave up",
    } | extra


def test_the_summary_keeps_start_types_apart_and_pairs_every_two_conditions_on_the_same_starts():
    rows = []
    for k in range(4):
        for condition in CONDITIONS:
            rows.append(_row(condition, "severe", condition != "default_only" or k == 0, start=f"feasible_{k}", time_s=4.0 + k))
            rows.append(_row(condition, "severe", condition == "fallback", start=f"infeasible_{k}", feasible=False))
    report = summarize_study(rows, ["none", "severe"])
    assert set(report["cells"]) == {"feasible", "infeasible"} and report["clusters"] == 8
    feasible, infeasible = report["cells"]["feasible"]["severe"], report["cells"]["infeasible"]["severe"]
    assert feasible["full"]["n"] == 4 and feasible["full"]["successes"] == 4 and feasible["full"]["time_to_success_s"] == 5.5
    assert feasible["default_only"]["successes"] == 1 and infeasible["full"]["successes"] == 0 and infeasible["fallback"]["successes"] == 4
    assert infeasible["full"]["reasons"] == {"gave up": 4} and infeasible["full"]["futile_time_s"] == 12.0
    pairs = report["pairs"]["feasible"]["severe"]
    assert len(pairs) == 6
    assert pairs["default_only - full"]["diff"] == pytest.approx(-0.75) and pairs["default_only - full"]["discordant"] == [0, 3]
    assert pairs["default_only - full"]["mcnemar_p"] == pytest.approx(0.25)
    assert report["pairs"]["infeasible"]["severe"]["full - fallback"]["diff"] == pytest.approx(-1.0)
    assert report["per_task"]["mug"]["feasible"]["severe"]["full"] == {"n": 4, "successes": 4}
    assert report["calibration"] is None  # no unimpaired level
    calibrated = summarize_study(
        [_row("default_only", "none", True, switch_time_share="0.2"), _row("default_only", "none", False, start="feasible_1")], ["none"]
    )
    assert calibrated["calibration"]["measured"] == pytest.approx(0.2) and calibrated["calibration"]["published"] == 0.174
    assert calibrated["calibration"]["within"]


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


def test_every_condition_and_level_meets_the_same_user_on_the_same_start_and_a_deterministic_level_one_user():
    specs = study.study_specs(STARTS, 2, ["none", "severe", "delay_moderate"], 0, 30.0)
    # 2 starts x 4 conditions x (none: 1 user, severe: 2 users, delay (deterministic): 1 user)
    assert len(specs) == 2 * 4 * (1 + 2 + 1) and len({s.trial_id for s in specs}) == len(specs)
    by_user = {}
    for spec in specs:
        by_user.setdefault((spec.start, spec.user), set()).add(spec.seed)
    assert all(len(seeds) == 1 for seeds in by_user.values())
    assert len({seeds.pop() for seeds in by_user.values()}) == 4
    assert {s.user for s in specs if s.impairment in ("none", "delay_moderate")} == {0}


def _fake_trial(spec):
    return {
        "success": spec.condition == "full",
        "failed": spec.condition != "full",
        "predicted_fail": not spec.start_feasible,
        "start_feasible": spec.start_feasible,
        "user": spec.user,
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
    assert first["complete"] and first["cells"]["feasible"]["none"]["full"]["success"] == 1.0
    lines = (tmp_path / "trials.csv").read_text().splitlines()
    (tmp_path / "trials.csv").write_text("\n".join(lines[:-2]) + "\n")  # two trials lost
    again = study.run_study(**kwargs)
    assert again["complete"] and again["ran"] == 2 and first["ran"] == 8
    assert json.loads((tmp_path / "study.json").read_text())["trials"] == 8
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
def test_a_small_study_runs_end_to_end_and_a_rerun_with_the_same_seed_is_identical(tmp_path):
    """1 task, a feasible and an infeasible start, 1 user, level severe, 4 conditions: 8
    simulations, twice (the second in another directory with the same starts)."""
    kwargs = dict(tasks=["mug"], starts=1, users=1, levels=["severe"], time_limit_s=25.0, progress=False, log=lambda m: None, workers=2)
    report = study.run_study(out=tmp_path / "a", **kwargs)
    assert report["complete"] and report["trials"] == 8 and not report["errors"]
    cells = report["cells"]
    assert set(cells) == {"feasible", "infeasible"} and all(set(c["severe"]) == set(CONDITIONS) for c in cells.values())
    for kind in cells.values():
        for cell in kind["severe"].values():
            assert cell["n"] == 1 and 0.0 <= cell["success_ci"][0] <= cell["success_ci"][1] <= 1.0
    rows = _csv_rows(tmp_path / "a" / "trials.csv")
    refused = [r for r in rows if r["condition"] in ("full", "fallback") and r["start_feasible"] == "False"]
    assert all(r["reason"] != "refused" and int(r["refusals"]) >= 1 for r in refused)  # a refusal does not end a trial
    assert all(math.isfinite(float(r["intended_effort"])) for r in rows)
    starts = json.loads((tmp_path / "a" / "starts.json").read_text())["tasks"]["mug"]
    assert all(start["start_distance_m"] >= 0.25 + OUTSIDE_MARGIN_M - 1e-9 for start in starts)  # outside the activation distance
    assert all(int(r["checks"]) >= 1 and float(r["charged_latency_s"]) > 0 for r in rows if r["condition"] != "default_only")
    assert all((tmp_path / "a" / name).stat().st_size > 0 for name in ("study_success.png", "study_time_infeasible.png", "study.json"))
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "starts.json").write_text((tmp_path / "a" / "starts.json").read_text())
    study.run_study(out=tmp_path / "b", **kwargs)
    again = {r["trial_id"]: r for r in _csv_rows(tmp_path / "b" / "trials.csv")}
    for row in rows:
        other = again[row["trial_id"]]
        assert {k: v for k, v in row.items() if k != "wall_time_s"} == {k: v for k, v in other.items() if k != "wall_time_s"}


def _csv_rows(path):
    import csv

    with open(path, newline="") as stream:
        return list(csv.DictReader(stream))
