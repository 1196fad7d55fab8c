"""The threshold study of the layered verdicts (sct_drake.experiments.table1.margins): the verdict under
any margins follows from a kinematic run and a confirm-everything run."""

from sct_drake.experiments.table1 import margins as study
from sct_drake.planning.feasibility import Margins


def _row(trial_id, failed, kind=None, measure=None, confirmed_feasible=False, kinematic_feasible=False):
    kinematic = {"feasible": kinematic_feasible, "decided_by": "kinematic", "time_s": 0.01, "kind": kind, "measure": measure, "detail": ""}
    confirmed = {"feasible": confirmed_feasible, "decided_by": "controller", "time_s": 0.2, "kind": kind, "measure": measure, "detail": ""}
    return {"trial_id": trial_id, "failed": failed, "kinematic": kinematic, "confirmed": confirmed}


def test_a_refusal_inside_the_margins_takes_the_controller_s_verdict_and_time_outside_the_kinematic_one():
    row = _row("a", False, "collision", 0.004, confirmed_feasible=True)
    assert study.verdict(row, Margins(0.005, 0.06)) == (False, 0.2, True)
    assert study.verdict(row, Margins(0.003, 0.06)) == (True, 0.01, False)


def test_a_kinematic_pass_or_a_refusal_without_a_measure_never_reaches_the_controller_layer():
    passed = _row("b", False, kinematic_feasible=True)
    clear = _row("c", True, "unreachable", None)
    for margins in (Margins.every_measured(), Margins()):
        assert study.verdict(passed, margins) == (False, 0.01, False)
        assert study.verdict(clear, margins) == (True, 0.01, False)


def test_the_summary_counts_the_confusion_per_margin_pair():
    rows = [
        _row("fp_fixed", False, "joint_limit", 0.03, confirmed_feasible=True),
        _row("tp", True, "joint_limit", 0.05, confirmed_feasible=False),
        _row("tn", False, kinematic_feasible=True),
        _row("fn", True, kinematic_feasible=True),
    ]
    cells = {(c["penetration_m"], c["deviation_m"]): c for c in study.summarize(rows, penetrations=(0.0,), deviations=(0.0, 0.04))}
    tight, wide = cells[(0.0, 0.0)], cells[(0.0, 0.04)]
    assert (tight["TP"], tight["FP"], tight["TN"], tight["FN"]) == (1, 1, 1, 1)
    assert (wide["TP"], wide["FP"], wide["TN"], wide["FN"]) == (1, 0, 2, 1) and wide["confirmed_share"] == 0.25
    assert wide["precision"] == 1.0 and wide["recall"] == 0.5


def test_a_folder_that_is_not_a_sweep_s_output_is_a_one_line_error_with_status_2(tmp_path, capsys):
    assert study.main([str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(tmp_path) in err[0] and "trials.csv" in err[0]


def test_the_calibration_set_names_the_seeds_and_the_world_the_margins_are_chosen_on(tmp_path):
    from sct_drake.experiments.table1.margins import calibration_set

    old, new = tmp_path / "old", tmp_path / "new"
    old.mkdir(), new.mkdir()
    (old / "trials.csv").write_text("trial_id,sweep_seed,predicted_fail,failed\na,0,True,True\n")
    (new / "trials.csv").write_text("trial_id,sweep_seed,mismatch,driver,predicted_fail,failed\nb,2,moderate,automaton,True,False\n")
    assert calibration_set([old, new]) == {"seeds": [0, 2], "mismatch": ["moderate", "none"], "drivers": ["automaton"]}
