"""``sweep --mismatch`` and ``--driver``: the report's added fields, resuming only the same world,
one-line option errors; and (slow) real trials: ``none`` reproduces the committed Table I rows,
a mismatched world is recorded with its seed and draws, both predictors in every row."""

import csv
import json
from pathlib import Path

import pytest
import sweep_fakes
from cli_helpers import run_cli
from sweep_fakes import make_specs

from sct_drake.errors import OptionError
from sct_drake.experiments.table1.metrics import agreement, kinematic_rows
from sct_drake.experiments.table1.sweep import default_out, run_sweep
from sct_drake.experiments.table1.trial import TrialSpec, run_trial
from sct_drake.scene.mismatch import Mismatch

COMMITTED = Path(__file__).resolve().parents[2] / "diagrams" / "figures" / "drawer_v_trials.csv"


def quiet(**kwargs):
    return dict(log=lambda message: None, progress=False, plots=False, **kwargs)


def test_the_report_keeps_its_fields_and_adds_mismatch_intervals_and_the_kinematic_predictor(tmp_path):
    report = run_sweep("drawer-v", out=tmp_path, specs=make_specs(6), trial_function=sweep_fakes.fake_trial, **quiet())
    for field in ("trials", "accuracy", "recall", "precision", "tp", "fp", "tn", "fn", "groups", "paper"):
        assert field in report
    assert report["mismatch"]["level"] == "none" and set(report["mismatch"]["parameters"]) == set(report["mismatch"]["sources"])
    assert set(report["intervals"]) == {"accuracy", "recall", "precision"}
    low, high = report["intervals"]["accuracy"]
    assert low <= report["accuracy"] <= high
    assert report["kinematic"]["trials"] == 0  # the fake rows carry no kinematic verdict
    assert report["driver"] == "automaton"


def test_a_sweep_resumes_only_in_the_same_world_and_with_the_same_driver(tmp_path):
    specs = make_specs(2)
    run_sweep("drawer-v", out=tmp_path, specs=specs, trial_function=sweep_fakes.fake_trial, **quiet())
    with pytest.raises(OptionError, match="recorded with --mismatch none, not moderate"):
        run_sweep("drawer-v", out=tmp_path, specs=specs, trial_function=sweep_fakes.fake_trial, mismatch=Mismatch(level="moderate"), **quiet())
    with pytest.raises(OptionError, match="recorded with --driver automaton, not user"):
        run_sweep("drawer-v", out=tmp_path, specs=specs, trial_function=sweep_fakes.fake_trial, driver="user", **quiet())


def test_the_default_output_folder_names_the_level_and_the_driver():
    assert default_out("drawer-v") == Path("results/drawer-v")
    assert default_out("drawer-v", None, Mismatch(level="severe"), "user") == Path("results/drawer-v-mismatch-severe-user")
    assert default_out("mug", None, Mismatch(level="none")) == Path("results/mug")


@pytest.mark.parametrize(
    "argv, named", [(["--mismatch", "huge"], "--mismatch"), (["--mismatch", "missing.yaml"], "missing.yaml"), (["--driver", "robot"], "--driver")]
)
def test_bad_mismatch_and_driver_options_exit_2_with_one_line(tmp_path, argv, named):
    status, out, err = run_cli(["sweep", "drawer-v", "--out", str(tmp_path / "out"), *argv])
    assert status == 2 and out == ""
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("usage:") and not line.startswith(" ")]
    assert len(lines) == 1 and named in lines[0]
    assert not (tmp_path / "out").exists()


def test_a_bad_mismatch_file_names_its_field(tmp_path):
    path = tmp_path / "world.yaml"
    path.write_text("level: moderate\ncom_shift_m: far\n")
    status, _, err = run_cli(["sweep", "drawer-v", "--mismatch", str(path), "--out", str(tmp_path / "out")])
    assert status == 2 and "field 'mismatch.com_shift_m' must be a number" in err


def test_agreement_counts_the_trials_both_sweeps_hold():
    a = [{"trial_id": "t1", "failed": "True"}, {"trial_id": "t2", "failed": "False"}, {"trial_id": "t3", "failed": "True"}]
    b = [{"trial_id": "t1", "failed": "True"}, {"trial_id": "t2", "failed": "True"}, {"trial_id": "t4", "failed": "True"}]
    assert agreement(a, b) == {"trials": 2, "agree": 1, "share": 0.5, "a_only": 0, "b_only": 1}
    rows = [{"trial_id": "t1", "predicted_fail": "True", "kinematic_predicted_fail": "False"}, {"trial_id": "t2", "predicted_fail": "True"}]
    assert kinematic_rows(rows) == [{"trial_id": "t1", "predicted_fail": "False", "kinematic_predicted_fail": "False"}]


def _committed(indices):
    rows = list(csv.DictReader(COMMITTED.open()))
    specs = []
    for index in indices:
        row = rows[index]
        cell = (float(row["cell_x"]), float(row["cell_y"]), float(row["cell_z"]))
        specs.append((TrialSpec("drawer-v", row["trial_id"], int(row["seed"]), row["scenario"], tuple(json.loads(row["object_xyz"])), cell), row))
    return specs


@pytest.mark.slow
def test_mismatch_none_reproduces_the_committed_table_i_trials():
    # A collision refused by the controller layer, a refusal decided by it after a marginal
    # kinematic failure, and a completed trial (seed 0 of docs/results.md).
    for spec, row in _committed([0, 5, 30]):
        result = run_trial(spec, Mismatch(level="none"))
        for column in ("predicted_fail", "failed", "prediction_step", "decided_by", "ground_truth_reason", "states", "start_configuration"):
            assert str(result[column]) == row[column], (spec.trial_id, column)
        assert result["mismatch"] == "none" and result["mismatch_drawn"] == ""


@pytest.mark.slow
def test_a_mismatched_sweep_records_its_draws_and_both_verdicts(tmp_path):
    specs = [spec for spec, _ in _committed([5, 30])]
    report = run_sweep("drawer-v", out=tmp_path, specs=specs, mismatch=Mismatch(level="moderate"), **quiet())
    assert report["complete"] and report["mismatch"]["level"] == "moderate"
    assert report["kinematic"]["trials"] == 2 and set(report["kinematic"]["intervals"]) == {"accuracy", "recall", "precision"}
    rows = list(csv.DictReader((tmp_path / "trials.csv").open()))
    for spec, row in zip(sorted(specs, key=lambda s: s.trial_id), sorted(rows, key=lambda r: r["trial_id"])):
        assert row["mismatch"] == "moderate" and int(row["mismatch_seed"]) == spec.seed
        drawn = json.loads(row["mismatch_drawn"])
        assert drawn["seed"] == spec.seed and len(drawn["mass_scale"]) == 9 and drawn["delay_periods"] == 1
        assert row["kinematic_predicted_fail"] in ("True", "False")


@pytest.mark.slow
def test_the_user_driver_keeps_the_prediction_and_drives_the_ground_truth_itself():
    # The prediction does not depend on who drives; the ground truth is the user's own run. On
    # this trial it reaches the Automaton's outcome through the same states, at its own pace
    # (docs/results.md, Table I under model mismatch: 398 of 400 trials agree).
    ((spec, row),) = _committed([30])
    result = run_trial(spec, driver="user")
    assert result["driver"] == "user"
    for column in ("predicted_fail", "prediction_step", "failed", "ground_truth_reason", "states"):
        assert str(result[column]) == row[column]
    assert float(result["sim_time_s"]) != pytest.approx(float(row["sim_time_s"]))  # the user's own pace, not the Automaton's
