"""``sct-drake sweep`` (Table I, Fig. 8, Fig. 9): scheduling, recording, resuming, metrics, plots.

All but the last test inject the fast fake trials of ``tests/sweep_fakes.py`` (module-level, so the
spawned worker processes can import them); the last runs the real trials (marked slow).
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import sweep_fakes
from cli_helpers import closed_port, run_cli, silent_server
from sweep_fakes import make_specs, outcome

from sct_drake.errors import OptionError, SctDrakeError
from sct_drake.experiments.table1 import sweep
from sct_drake.experiments.table1.metrics import at_rest_note, compute_metrics, metrics_report, valid_rows
from sct_drake.experiments.table1.sweep import run_sweep

HERE = Path(__file__).resolve().parent.parent  # tests/, beside sweep_fakes.py
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def read_rows(out: Path) -> list[dict]:
    with open(out / "trials.csv", newline="") as f:
        return list(csv.DictReader(f))


def assert_each_once(out: Path, specs) -> list[dict]:
    rows = read_rows(out)
    ids = [row["trial_id"] for row in rows]
    assert sorted(ids) == sorted(spec.trial_id for spec in specs)
    assert len(ids) == len(set(ids))
    return rows


def expected_metrics(ks) -> dict:
    rows = [dict(zip(("predicted_fail", "failed"), outcome(k))) for k in ks]
    return compute_metrics(rows)


def quiet(**kwargs):
    return dict(log=lambda message: None, progress=False, **kwargs)


# ------------------------------------------------------------------------------------------------
# metrics


def test_metrics_match_hand_computed_values_of_table_i_real_robot():
    # The paper's real-robot row, 20(9), accuracy 0.80, recall 0.89, precision 0.73, is TP 8 FP 3 TN 8 FN 1.
    rows = (
        [{"predicted_fail": "True", "failed": "True"}] * 8
        + [{"predicted_fail": "True", "failed": "False"}] * 3
        + [{"predicted_fail": "False", "failed": "False"}] * 8
        + [{"predicted_fail": "False", "failed": "True"}]
    )
    m = compute_metrics(rows)
    assert (m["trials"], m["failed"], m["predicted_fail"]) == (20, 9, 11)
    assert (m["tp"], m["fp"], m["tn"], m["fn"]) == (8, 3, 8, 1)
    assert m["accuracy"] == pytest.approx(16 / 20)
    assert m["recall"] == pytest.approx(8 / 9)
    assert m["precision"] == pytest.approx(8 / 11)
    assert m["failure_share"] == pytest.approx(9 / 20)
    assert round(m["recall"], 2) == 0.89 and round(m["precision"], 2) == 0.73


def test_metrics_zero_denominators_are_none():
    none_failed = compute_metrics([{"predicted_fail": False, "failed": False}] * 3)
    assert none_failed["accuracy"] == 1.0 and none_failed["recall"] is None and none_failed["precision"] is None
    assert none_failed["failure_share"] == 0.0
    # every trial failed, none predicted: recall 0, precision undefined
    missed = compute_metrics([{"predicted_fail": "0", "failed": "1"}] * 2)
    assert missed["accuracy"] == 0.0 and missed["recall"] == 0.0 and missed["precision"] is None
    empty = compute_metrics([])
    assert empty["trials"] == 0 and all(empty[k] is None for k in ("accuracy", "recall", "precision", "failure_share"))
    with pytest.raises(ValueError, match="booleans"):
        compute_metrics([{"predicted_fail": "", "failed": True}])


def test_rows_marked_invalid_are_not_trials_of_the_metrics():
    rows = [
        {"predicted_fail": "True", "failed": "True", "valid": "False"},
        {"predicted_fail": "True", "failed": "False", "valid": "True"},
        {"predicted_fail": "False", "failed": "False"},
    ]
    kept = valid_rows(rows)
    assert kept == rows[1:]
    m = compute_metrics(kept)
    assert (m["trials"], m["tp"], m["fp"], m["tn"]) == (2, 0, 1, 1) and m["precision"] == 0.0 and m["recall"] is None


def test_ground_truth_reasons_are_counted_once_per_reason_whatever_time_the_trial_came_to_rest():
    rows = [
        {"predicted_fail": "True", "failed": "True", "ground_truth_reason": "unreachable: no transition from grasp within 25 s" + at_rest_note(t)}
        for t in (4.2, 10.71, 10.7, 0.04)
    ]
    rows.append({"predicted_fail": "True", "failed": "True", "ground_truth_reason": "unreachable: no transition from grasp within 25 s"})
    reasons = metrics_report("drawer-v", rows)["ground_truth_reasons"]
    assert reasons == {"unreachable: no transition from grasp within 25 s (came to rest)": 4, "unreachable: no transition from grasp within 25 s": 1}


# ------------------------------------------------------------------------------------------------
# running, recording, resuming


def test_two_workers_record_every_trial_once_with_metrics_and_heatmap(tmp_path):
    specs = make_specs(8, sleep_s=0.35)
    report = run_sweep("drawer-v", workers=2, out=tmp_path, specs=specs, trial_function=sweep_fakes.fake_trial, **quiet())
    rows = assert_each_once(tmp_path, specs)
    assert len({row["pid"] for row in rows}) == 2  # both worker processes ran trials
    assert os.getpid() not in {int(row["pid"]) for row in rows}
    # the spec's inputs are added to the rows
    row = next(r for r in rows if r["trial_id"] == specs[3].trial_id)
    assert float(row["cell_x"]) == specs[3].cell[0] and float(row["object_y"]) == specs[3].object_xyz[1]
    assert row["sweep_seed"] == "0" and row["note"] == 'a "quoted", comma-laden\nvalue'
    want = expected_metrics(range(8))
    for key in ("trials", "failed", "tp", "fp", "tn", "fn", "accuracy", "recall", "precision"):
        assert report[key] == want[key], key
    assert report["complete"] and report["ran"] == 8 and report["resumed"] == 0 and report["errors"] == []
    on_disk = json.loads((tmp_path / "metrics.json").read_text())
    assert on_disk["accuracy"] == want["accuracy"] and on_disk["paper"]["trials"] == 447
    assert set(on_disk["groups"]["metrics"]) == {"0.0", "-0.15"}
    png = tmp_path / "fig8_heatmaps.png"
    assert report["plots"] == [str(png)] and png.stat().st_size > 5000 and png.read_bytes()[:8] == PNG_SIGNATURE


def test_interrupted_sweep_resumes_without_duplicates(tmp_path):
    specs = make_specs(10)
    stop_after = 3

    def stop(row, done, total):
        if done == stop_after:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep("drawer-v", workers=2, out=tmp_path, specs=specs, trial_function=sweep_fakes.fake_trial, on_result=stop, **quiet())
    first = read_rows(tmp_path)
    assert len(first) == stop_after
    seen = []
    report = run_sweep(
        "drawer-v",
        workers=2,
        out=tmp_path,
        specs=specs,
        trial_function=sweep_fakes.fake_trial,
        on_result=lambda row, done, total: seen.append(row["trial_id"]),
        **quiet(),
    )
    assert report["resumed"] == stop_after and report["ran"] == len(specs) - stop_after
    assert not set(seen) & {row["trial_id"] for row in first}
    assert_each_once(tmp_path, specs)
    assert report["trials"] == len(specs) and report["complete"]
    # a third run has nothing to do
    again = run_sweep("drawer-v", workers=2, out=tmp_path, specs=specs, trial_function=sweep_fakes.fake_trial, **quiet())
    assert again["ran"] == 0 and again["resumed"] == len(specs) and again["accuracy"] == report["accuracy"]
    assert_each_once(tmp_path, specs)


def test_keyboard_interrupt_inside_a_worker_stops_the_sweep(tmp_path):
    specs = make_specs(8)
    with pytest.raises(KeyboardInterrupt):
        run_sweep("drawer-v", workers=2, out=tmp_path, specs=specs, trial_function=sweep_fakes.interrupting_trial, **quiet())
    recorded = {row["trial_id"] for row in read_rows(tmp_path)} if (tmp_path / "trials.csv").exists() else set()
    assert specs[5].trial_id not in recorded
    run_sweep("drawer-v", workers=2, out=tmp_path, specs=specs, trial_function=sweep_fakes.fake_trial, **quiet())
    assert_each_once(tmp_path, specs)


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_signal_to_a_sweep_process_then_rerun(tmp_path, signum):
    n = 160  # 0.15 s each on 2 workers: 12 s left to run when the signal comes, even on a loaded machine (48 ran out under a study on both cores)
    process = subprocess.Popen(
        [sys.executable, str(HERE / "sweep_fakes.py"), str(tmp_path), str(n)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    csv_path = tmp_path / "trials.csv"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and process.poll() is None:
        if csv_path.exists() and csv_path.read_text().count("\n") >= 4:  # header + >= 3 rows (plus the multi-line notes)
            break
        time.sleep(0.05)
    assert process.poll() is None, process.communicate()
    process.send_signal(signum)
    _, err = process.communicate(timeout=30)
    assert process.returncode == 130, err
    assert "interrupted:" in err and "rerun" in err
    recorded = read_rows(tmp_path)
    assert 1 <= len(recorded) < n
    specs = make_specs(n, sleep_s=0.15)
    report = run_sweep("drawer-v", workers=2, out=tmp_path, specs=specs, trial_function=sweep_fakes.fake_trial, plots=False, **quiet())
    assert report["resumed"] == len(recorded) and report["complete"]
    assert_each_once(tmp_path, specs)


def test_truncated_last_line_and_bad_rows_are_repaired(tmp_path):
    specs = make_specs(6)
    run_sweep("drawer-v", workers=1, out=tmp_path, specs=specs[:3], trial_function=sweep_fakes.fake_trial, plots=False, **quiet())
    csv_path = tmp_path / "trials.csv"
    text = csv_path.read_text()
    lines = text.splitlines(keepends=True)
    header = lines[0]
    # a duplicated row (the first data record again) and a line cut by a kill
    first_record = next(csv.reader(io.StringIO(text.split("\n", 1)[1], newline="")))
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow(first_record)
    csv_path.write_text(text + buffer.getvalue() + f"{specs[3].trial_id},drawer-v,10")
    logs = []
    report = run_sweep(
        "drawer-v", workers=1, out=tmp_path, specs=specs, trial_function=sweep_fakes.fake_trial, plots=False, log=logs.append, progress=False
    )
    assert any("repaired" in line and "truncated" in line for line in logs)
    assert report["resumed"] == 3 and report["ran"] == 3
    assert_each_once(tmp_path, specs)
    assert csv_path.read_text().startswith(header) and csv_path.read_text().endswith("\n")
    # a CSV cut inside its header only
    csv_path.write_text("trial_id,experi")
    report = run_sweep("drawer-v", workers=1, out=tmp_path, specs=specs[:2], trial_function=sweep_fakes.fake_trial, plots=False, **quiet())
    assert report["resumed"] == 0 and report["ran"] == 2
    assert_each_once(tmp_path, specs[:2])


def test_a_crashed_worker_is_replaced_and_its_trial_rerun(tmp_path):
    specs = make_specs(6, marker=str(tmp_path / "crashed"))
    logs = []
    report = run_sweep(
        "drawer-v",
        workers=2,
        out=tmp_path / "out",
        specs=specs,
        trial_function=sweep_fakes.crash_once_trial,
        plots=False,
        log=logs.append,
        progress=True,
        progress_stream=io.StringIO(),
    )
    assert (tmp_path / "crashed").exists()
    assert report["complete"] and report["errors"] == []
    assert_each_once(tmp_path / "out", specs)


def test_a_raising_trial_is_reported_not_recorded_and_retried_on_rerun(tmp_path):
    specs = make_specs(5)
    stream = io.StringIO()
    report = run_sweep(
        "drawer-v",
        workers=2,
        out=tmp_path,
        specs=specs,
        trial_function=sweep_fakes.raising_trial,
        plots=False,
        log=lambda m: None,
        progress=True,
        progress_stream=stream,
    )
    assert [e["trial_id"] for e in report["errors"]] == [specs[2].trial_id] and "boom" in report["errors"][0]["error"]
    assert not report["complete"] and report["trials"] == 4
    assert "[5/5]" in stream.getvalue() and "errors 1" in stream.getvalue()
    report = run_sweep("drawer-v", workers=2, out=tmp_path, specs=specs, trial_function=sweep_fakes.fake_trial, plots=False, **quiet())
    assert report["ran"] == 1 and report["complete"]
    assert_each_once(tmp_path, specs)
    # a row without the ground truth is an error too
    report = run_sweep("drawer-v", workers=1, out=tmp_path / "bad", specs=specs[:2], trial_function=sweep_fakes.bad_row_trial, plots=False, **quiet())
    assert [e["trial_id"] for e in report["errors"]] == [specs[1].trial_id] and "failed" in report["errors"][0]["error"]


def test_resume_refuses_another_seed_or_experiment(tmp_path):
    specs = make_specs(2)
    run_sweep("drawer-v", out=tmp_path, specs=specs, trial_function=sweep_fakes.fake_trial, plots=False, **quiet())
    with pytest.raises(OptionError, match="--seed 0"):
        run_sweep("drawer-v", out=tmp_path, seed=1, specs=specs, trial_function=sweep_fakes.fake_trial, **quiet())
    with pytest.raises(OptionError, match="'drawer-v' trials"):
        run_sweep("mug", out=tmp_path, specs=make_specs(2, "mug"), trial_function=sweep_fakes.fake_trial, **quiet())
    # a spec list that lost some trials: the extra rows stay in the CSV but out of the metrics
    report = run_sweep("drawer-v", out=tmp_path, specs=specs[:1], trial_function=sweep_fakes.fake_trial, plots=False, **quiet())
    assert report["trials"] == 1 and report["ignored_rows"] == 1


def test_mug_sweep_writes_fig9(tmp_path):
    specs = make_specs(12, "mug")
    report = run_sweep("mug", workers=2, out=tmp_path, specs=specs, trial_function=sweep_fakes.fake_trial, **quiet())
    png = tmp_path / "fig9_mug.png"
    assert report["plots"] == [str(png)] and png.stat().st_size > 5000 and png.read_bytes()[:8] == PNG_SIGNATURE
    assert set(report["groups"]["metrics"]) == {"near_limit", "good"}
    rows = read_rows(tmp_path)
    assert {row["start"] for row in rows} == {"near_limit", "good"} and all(row["activation_dx"] for row in rows)


def test_dask_scheduler(tmp_path):
    import dask.distributed as distributed  # in the dev extra: CI runs this

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        specs = make_specs(6)
        report = run_sweep(
            "drawer-v", scheduler=cluster.scheduler_address, out=tmp_path, specs=specs, trial_function=sweep_fakes.fake_trial, plots=False, **quiet()
        )
    assert report["complete"] and report["accuracy"] == expected_metrics(range(6))["accuracy"]
    assert_each_once(tmp_path, specs)


# ------------------------------------------------------------------------------------------------
# the output directory: lock, header rows, worker cleanup, spec cache; the Dask connection


def _wait_for(predicate, timeout: float, what: str, process=None):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        if process is not None and process.poll() is not None:
            raise AssertionError(f"the sweep ended before {what}: {process.communicate()}")
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


def _start_fake_sweep(out: Path, n: int) -> subprocess.Popen:
    """``tests/sweep_fakes.py OUT N`` (N fake trials of 0.15 s on two workers), once it holds the lock."""
    process = subprocess.Popen(
        [sys.executable, str(HERE / "sweep_fakes.py"), str(out), str(n)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    lock = out / ".lock"
    _wait_for(lambda: lock.exists() and lock.read_text().strip() == str(process.pid), 60, "the lock", process)
    return process


def test_a_second_sweep_into_a_locked_out_exits_2_at_once_and_the_first_records_every_trial_once(tmp_path, monkeypatch):
    n = 30
    first = _start_fake_sweep(tmp_path, n)
    try:
        monkeypatch.setattr(sweep, "default_trial_function", lambda: sweep_fakes.fake_trial)
        monkeypatch.setattr(sweep, "default_specs", lambda experiment, n, seed, **kwargs: make_specs(n, experiment))
        started = time.perf_counter()
        status, out, err = run_cli(["sweep", "drawer-v", "--trials", str(n), "--out", str(tmp_path)])
        refused_in = time.perf_counter() - started
        assert status == 2 and out == "" and len(err.strip().splitlines()) == 1, err
        assert f"in use by another sweep (pid {first.pid}" in err and str(tmp_path) in err
        assert refused_in < 1.0, refused_in
        # the command itself, in a process of its own: exit status 2, one line
        second = subprocess.run(
            [sys.executable, "-m", "sct_drake.cli", "sweep", "drawer-v", "--out", str(tmp_path)], capture_output=True, text=True, timeout=60
        )
        assert second.returncode == 2 and second.stdout == "", second.stderr
        assert second.stderr.splitlines() == [
            f"sct-drake: error: --out '{tmp_path}' is in use by another sweep (pid {first.pid}, "
            f"lock {tmp_path / '.lock'}); wait for it to finish or use another --out"
        ]
        assert first.poll() is None, "the first sweep should still be running"
    finally:
        _, first_err = first.communicate(timeout=120)
    assert first.returncode == 0, first_err
    assert_each_once(tmp_path, make_specs(n))
    assert (tmp_path / "trials.csv").read_text().count("trial_id,") == 1  # one header
    # the lock is free again, and its pid is gone with it
    assert (tmp_path / ".lock").read_text() == ""
    report = run_sweep("drawer-v", out=tmp_path, specs=make_specs(n), trial_function=sweep_fakes.fake_trial, plots=False, **quiet())
    assert report["ran"] == 0 and report["resumed"] == n


def test_the_lock_is_held_for_the_whole_sweep_and_released_after_an_error(tmp_path):
    from sct_drake.experiments.outdir import OutLock

    seen = []

    def try_second(row, done, total):
        with pytest.raises(OptionError, match=f"pid {os.getpid()}"):
            OutLock(tmp_path).acquire()
        seen.append(done)

    run_sweep("drawer-v", out=tmp_path, specs=make_specs(3), trial_function=sweep_fakes.fake_trial, plots=False, on_result=try_second, **quiet())
    assert seen == [1, 2, 3]
    with pytest.raises(OptionError, match="--seed 0"):  # refused inside the lock ...
        run_sweep("drawer-v", out=tmp_path, seed=1, specs=make_specs(3), trial_function=sweep_fakes.fake_trial, **quiet())
    with OutLock(tmp_path):  # ... which is released all the same
        pass


def _descendants(pid: int) -> list[int]:
    parents = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            parents.setdefault(int(fields[1]), []).append(int(entry))
    found, todo = [], [pid]
    while todo:
        children = parents.get(todo.pop(), [])
        found += children
        todo += children
    return found


def _running(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie is gone
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process table from /proc")
def test_sigkill_of_a_sweep_leaves_no_process_behind(tmp_path):
    n = 40
    process = _start_fake_sweep(tmp_path, n)
    csv_path = tmp_path / "trials.csv"
    _wait_for(lambda: csv_path.exists() and len(read_rows(tmp_path)) >= 2, 60, "two rows", process)
    workers = _descendants(process.pid)
    assert len(workers) >= 2, workers  # two workers (and multiprocessing's resource tracker)
    killed = time.monotonic()
    process.kill()
    process.wait(timeout=10)
    _wait_for(lambda: not any(_running(pid) for pid in workers), 5.0 - (time.monotonic() - killed), f"the workers {workers} to exit")
    print(f"workers gone {time.monotonic() - killed:.2f} s after SIGKILL")
    process.communicate(timeout=10)  # the pipes close with the last worker
    recorded = read_rows(tmp_path)
    assert 2 <= len(recorded) < n
    report = run_sweep("drawer-v", workers=2, out=tmp_path, specs=make_specs(n), trial_function=sweep_fakes.fake_trial, plots=False, **quiet())
    assert report["complete"] and report["resumed"] == len(recorded)
    assert_each_once(tmp_path, make_specs(n))


def test_a_repeated_header_is_no_data_row_and_the_csv_is_repaired(tmp_path):
    specs = make_specs(4)
    run_sweep("drawer-v", out=tmp_path, specs=specs[:2], trial_function=sweep_fakes.fake_trial, plots=False, **quiet())
    csv_path = tmp_path / "trials.csv"
    text = csv_path.read_text()
    header = text.splitlines(keepends=True)[0]
    csv_path.write_text(text + header)  # what two sweeps into one directory used to leave
    logs = []
    report = run_sweep("drawer-v", out=tmp_path, specs=specs, trial_function=sweep_fakes.fake_trial, plots=False, log=logs.append, progress=False)
    assert any("repaired" in line and "repeated header" in line for line in logs), logs
    assert report["resumed"] == 2 and report["ran"] == 2 and report["complete"]
    assert_each_once(tmp_path, specs)
    assert csv_path.read_text().count(header) == 1
    # a resume after the repair has nothing to do and nothing to refuse
    assert run_sweep("drawer-v", out=tmp_path, specs=specs, trial_function=sweep_fakes.fake_trial, plots=False, **quiet())["ran"] == 0


def _csv_text(rows) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerows(rows)
    return buffer.getvalue()


@pytest.mark.parametrize(
    "rows, message",
    [
        (
            [
                ["trial_id", "experiment", "predicted_fail", "failed"],
                ["a", "drawer-v", "True", "False"],
                ["trial_id", "failed", "predicted_fail", "experiment"],
                ["b", "True", "False", "drawer-v"],
            ],
            "second header, with other columns",
        ),
        ([["trial_id", "experiment", "predicted_fail"], ["a", "drawer-v", "True"]], "no 'failed' column"),
        ([["trial_id", "failed", "predicted_fail", "failed"], ["a", "True", "False", "True"]], "'failed' named twice"),
    ],
)
def test_a_header_that_cannot_be_trusted_is_refused(tmp_path, rows, message):
    (tmp_path / "trials.csv").write_text(_csv_text(rows))
    before = (tmp_path / "trials.csv").read_text()
    with pytest.raises(OptionError, match=message):
        run_sweep("drawer-v", out=tmp_path, specs=make_specs(2), trial_function=sweep_fakes.fake_trial, **quiet())
    assert (tmp_path / "trials.csv").read_text() == before


def test_a_row_whose_outcome_is_no_boolean_is_dropped(tmp_path):
    specs = make_specs(3)
    header = ["trial_id", "experiment", "sweep_seed", "predicted_fail", "failed"]
    (tmp_path / "trials.csv").write_text(
        _csv_text([header, [specs[0].trial_id, "drawer-v", "0", "True", "False"], [specs[1].trial_id, "drawer-v", "0", "maybe", "False"]])
    )
    report = run_sweep("drawer-v", out=tmp_path, specs=specs, trial_function=sweep_fakes.fake_trial, plots=False, **quiet())
    assert report["resumed"] == 1 and report["ran"] == 2 and report["complete"]
    assert_each_once(tmp_path, specs)


def _fake_drawer_v_specs(calls):
    from sct_drake.experiments.table1.trial import TrialSpec

    def drawer_v_specs(n_trials, seed=0, *, scenario="drawer_v", progress=None):
        calls.append((n_trials, seed))
        for done in range(1, 11):
            if progress is not None:
                progress(done, 10, "IK probes of the grid cells:")
        return [
            TrialSpec("drawer-v", f"x+0.00_y0.40_z{0.1 * k:.2f}_k0", seed * 100_000 + k, scenario, (1.0, -0.1, 0.1 * k), (0.0, 0.4, 0.1 * k))
            for k in range(n_trials)
        ]

    return drawer_v_specs


def test_drawn_specs_are_cached_in_out_so_a_resume_does_not_draw_them_again(tmp_path, monkeypatch):
    from sct_drake.experiments import outdir
    from sct_drake.experiments.table1 import trial

    calls = []
    monkeypatch.setattr(trial, "drawer_v_specs", _fake_drawer_v_specs(calls))
    stream, logs = io.StringIO(), []
    kwargs = dict(out=tmp_path, trial_function=sweep_fakes.spec_trial, plots=False, progress_stream=stream, log=logs.append)
    first = run_sweep("drawer-v", 5, **kwargs)
    assert calls == [(5, 0)] and first["ran"] == 5 and first["complete"]
    assert "drawing the trial specs" in stream.getvalue() and "IK probes of the grid cells: 10/10" in stream.getvalue()
    cache = outdir.spec_cache_path(tmp_path, "drawer-v", 5, 0)
    assert cache.exists() and json.loads(cache.read_text())["trials"] == 5
    again = run_sweep("drawer-v", 5, **kwargs)
    assert calls == [(5, 0)] and again["ran"] == 0 and again["resumed"] == 5
    assert any("read from" in line for line in logs)
    # the specs read back equal the ones drawn (tuples and all)
    assert [s for s in outdir.cached_specs(tmp_path, "drawer-v", 5, 0, None, lambda m: None)] == _fake_drawer_v_specs([])(5)
    # another --trials is another key; a cache drawn by other code or unreadable is drawn again
    run_sweep("drawer-v", 6, **kwargs)
    assert calls == [(5, 0), (6, 0)]
    data = json.loads(cache.read_text())
    data["fingerprint"] = "0" * 64
    cache.write_text(json.dumps(data))
    run_sweep("drawer-v", 5, **kwargs)
    assert calls[-1] == (5, 0) and len(calls) == 3 and any("drawn by other code" in line for line in logs)
    cache.write_text('{"specs": [')
    run_sweep("drawer-v", 5, **kwargs)
    assert len(calls) == 4 and any("unreadable" in line for line in logs)
    assert json.loads(cache.read_text())["fingerprint"] != "0" * 64


def test_dask_connect_to_a_silent_server_or_a_closed_port_fails_in_one_line_without_hanging():
    from sct_drake.experiments.runner import connect_dask

    server, accepted = silent_server()
    try:
        started = time.monotonic()
        with pytest.raises(OptionError, match="is not a Dask scheduler .it accepted the connection but sent no Dask handshake"):
            connect_dask(f"tcp://127.0.0.1:{server.getsockname()[1]}", timeout=1.5)
        assert time.monotonic() - started < 5 and accepted
    finally:
        server.close()
    port = closed_port()
    started = time.monotonic()
    with pytest.raises(OptionError, match=f"connection refused .nothing listens on port {port}"):
        connect_dask(f"tcp://127.0.0.1:{port}")
    assert time.monotonic() - started < 2
    with pytest.raises(OptionError, match="not an address of the form"):
        connect_dask("localhost")


@pytest.mark.parametrize(
    ("address", "parsed"),
    [
        ("127.0.0.1:8786", ("tcp", "127.0.0.1", 8786)),
        ("tcp://scheduler.example:1", ("tcp", "scheduler.example", 1)),
        ("TLS://10.0.0.5:65535", ("tls", "10.0.0.5", 65535)),
        ("ws://h:8786/", ("ws", "h", 8786)),
        ("wss://[::1]:8786", ("wss", "::1", 8786)),
    ],
)
def test_a_scheduler_address_is_parsed_into_scheme_host_and_port(address, parsed):
    from sct_drake.experiments.runner import parse_scheduler_address

    assert parse_scheduler_address(address) == parsed


@pytest.mark.parametrize(
    ("address", "message"),
    [
        ("inproc://x", "no Dask scheduler of this process listens there"),
        ("inproc://192.0.2.9/1/1", "no Dask scheduler of this process listens there"),
        ("tcp://127.0.0.1:99999", "port 99999 is not in 1..65535"),
        ("tcp://127.0.0.1:0", "port 0 is not in 1..65535"),
        ("tcp://127.0.0.1:-5", "the port '-5' is not a number"),
        ("tcp://127.0.0.1:", "the port '' is not a number"),
        ("tcp://127.0.0.1:８７８６", "is not a number"),  # full-width digits are no port
        ("tcp://:8786", "the host is empty"),
        ("tcp://[]:8786", "the host is empty"),
        ("http://127.0.0.1:8786", "unknown scheme 'http://'"),
        ("ucx://127.0.0.1:8786", "unknown scheme 'ucx://'"),
        ("tcp://::1:8786", "an IPv6 host goes in brackets"),
        ("tcp://[::1]8786", "not an address of the form"),
        ("localhost", "not an address of the form"),
    ],
)
def test_a_malformed_scheduler_address_is_refused_before_connecting(address, message, monkeypatch):
    import socket

    from sct_drake.experiments import runner

    def no_connection(*args, **kwargs):
        raise AssertionError("connected")

    monkeypatch.setattr(socket, "create_connection", no_connection)
    for check in (runner.parse_scheduler_address, runner.connect_dask):
        with pytest.raises(OptionError, match=rf"^--scheduler '{re.escape(address)}': .*{re.escape(message)}"):
            check(address)


def test_a_malformed_scheduler_address_is_refused_before_out_is_created(tmp_path):
    out = tmp_path / "never"
    with pytest.raises(OptionError, match="port 99999"):
        run_sweep("mug", scheduler="tcp://127.0.0.1:99999", out=out, specs=make_specs(2, "mug"), trial_function=sweep_fakes.fake_trial, **quiet())
    assert not out.exists()


def test_a_scheduler_without_workers_is_refused_after_the_wait_with_that_reason(tmp_path, monkeypatch):
    import dask.distributed as distributed

    from sct_drake.experiments import runner

    assert runner.DASK_WORKER_WAIT_S == 30.0
    monkeypatch.setattr(runner, "DASK_WORKER_WAIT_S", 0.5)
    with distributed.LocalCluster(n_workers=0, processes=False, host="127.0.0.1", protocol="tcp", dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        started = time.monotonic()
        with pytest.raises(OptionError, match=rf"^--scheduler: the Dask scheduler at '{re.escape(address)}' has no workers after 0.5 s"):
            run_sweep("mug", scheduler=address, out=tmp_path, specs=make_specs(2, "mug"), trial_function=sweep_fakes.fake_trial, **quiet())
        assert time.monotonic() - started < 5
        with pytest.raises(OptionError, match="has no workers after 0.2 s"):
            runner.connect_dask(address, worker_wait=0.2)
        _wait_for(lambda: set(cluster.scheduler.clients) <= {"fire-and-forget"}, 5, "the refused clients to be closed")
    assert not (tmp_path / "trials.csv").exists()


def test_a_scheduler_beyond_the_loopback_without_tls_is_taken_with_a_one_line_warning(monkeypatch):
    from sct_drake.experiments import runner

    warning = runner.untrusted_scheduler_warning("tcp://203.0.113.7:8786")
    assert (
        warning.startswith("sct-drake: warning: --scheduler 'tcp://203.0.113.7:8786' is not a loopback address and is not reached over tls://")
        and "unpickled" in warning
        and "\n" not in warning
    )
    assert runner.untrusted_scheduler_warning("203.0.113.7:8786").startswith("sct-drake: warning:")
    for trusted in (
        "tls://203.0.113.7:8786",
        "wss://203.0.113.7:8786",
        "tcp://127.0.0.1:8786",
        "localhost:8786",
        "tcp://[::1]:8786",
        "tcp://127.8.9.10:1",
    ):
        assert runner.untrusted_scheduler_warning(trusted) is None, trusted
    monkeypatch.setattr(runner.socket, "getaddrinfo", lambda host, port: [(None, None, None, "", ("127.0.1.1", 0))])
    assert runner.is_loopback("my-laptop")  # a name whose every address is a loopback one
    monkeypatch.setattr(
        runner.socket, "getaddrinfo", lambda host, port: [(None, None, None, "", ("127.0.1.1", 0)), (None, None, None, "", ("192.0.2.4", 0))]
    )
    assert not runner.is_loopback("my-laptop")


def test_a_real_scheduler_on_a_non_loopback_address_logs_the_warning_once():
    import dask.distributed as distributed
    from distributed.utils import get_ip

    from sct_drake.experiments import runner

    ip = get_ip()
    if runner.is_loopback(ip):
        pytest.skip("this machine has no address beyond the loopback")
    logs: list[str] = []
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, host=ip, protocol="tcp", dashboard_address=None) as cluster:
        runner.connect_dask(cluster.scheduler_address, log=logs.append).close()
    assert len(logs) == 1 and logs[0].startswith(f"sct-drake: warning: --scheduler '{cluster.scheduler_address}' is not a loopback")


def test_metrics_json_is_written_before_the_figure(tmp_path, monkeypatch):
    from sct_drake.experiments.table1 import figures

    seen = []
    drawn = figures.plot_fig9

    def plot(rows, path):
        seen.append(json.loads((tmp_path / "metrics.json").read_text()))
        return drawn(rows, path)

    monkeypatch.setattr(figures, "plot_fig9", plot)
    report = run_sweep("mug", out=tmp_path, specs=make_specs(4, "mug"), trial_function=sweep_fakes.fake_trial, **quiet())
    assert len(seen) == 1 and seen[0]["ran"] == 4 and seen[0]["plots"] == []  # the numbers were on disk first
    final = json.loads((tmp_path / "metrics.json").read_text())
    assert final["plots"] == report["plots"] == [str(tmp_path / "fig9_mug.png")]
    assert (tmp_path / "fig9_mug.png").read_bytes().startswith(PNG_SIGNATURE)
    assert [p.name for p in tmp_path.iterdir() if "partial" in p.name or p.name.endswith(".tmp")] == []


def test_a_figure_that_cannot_be_written_is_one_error_naming_it_and_leaves_no_cut_off_file(tmp_path, monkeypatch):
    import errno

    from sct_drake.errors import OutputError
    from sct_drake.experiments.table1 import figures

    def disk_full(rows, path):
        Path(path).write_bytes(b"\x89PNG")  # cut off
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(figures, "plot_fig9", disk_full)
    with pytest.raises(OutputError, match=rf"^cannot write the figure {tmp_path}/fig9_mug.png: No space left on device \(the 4 rows"):
        run_sweep("mug", out=tmp_path, specs=make_specs(4, "mug"), trial_function=sweep_fakes.fake_trial, **quiet())
    assert json.loads((tmp_path / "metrics.json").read_text())["ran"] == 4 and len(read_rows(tmp_path)) == 4
    assert sorted(p.name for p in tmp_path.iterdir() if p.suffix == ".png" or "partial" in p.name) == []


def test_metrics_json_that_cannot_be_written_is_one_error_naming_it_with_the_rows_kept(tmp_path, monkeypatch):
    import errno

    from sct_drake.errors import OutputError

    real_write_text = Path.write_text

    def write_text(self, text, *args, **kwargs):
        if self.name == "metrics.json.tmp":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write_text(self, text, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", write_text)
    with pytest.raises(OutputError, match=rf"^cannot write {tmp_path}/metrics.json: No space left on device \(the 3 rows are kept"):
        run_sweep("mug", out=tmp_path, specs=make_specs(3, "mug"), trial_function=sweep_fakes.fake_trial, **quiet())
    assert len(read_rows(tmp_path)) == 3 and not (tmp_path / "fig9_mug.png").exists()
    assert not (tmp_path / "metrics.json").exists() and not (tmp_path / "metrics.json.tmp").exists()


def test_a_row_that_cannot_be_appended_is_one_error_naming_trials_csv(tmp_path, monkeypatch):
    import errno

    from sct_drake.errors import OutputError
    from sct_drake.experiments.table1.trial_log import TrialLog

    log = TrialLog(tmp_path / "trials.csv", log=lambda message: None)
    log.append({"trial_id": "a", "predicted_fail": True, "failed": False})
    real_fsync = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (_ for _ in ()).throw(OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))))
    with pytest.raises(OutputError, match=rf"^cannot append to {tmp_path}/trials.csv: No space left on device \(the 1 rows before"):
        log.append({"trial_id": "b", "predicted_fail": True, "failed": False})
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert [row["trial_id"] for row in read_rows(tmp_path)][:1] == ["a"]


@pytest.mark.slow
def test_dask_connect_with_the_default_timeout_gives_up_within_15_s(tmp_path):
    server, _ = silent_server()
    started = time.monotonic()
    try:
        status, out, err = run_cli(["sweep", "mug", "--scheduler", f"127.0.0.1:{server.getsockname()[1]}", "--out", str(tmp_path)])
    finally:
        server.close()
    took = time.monotonic() - started
    print(f"gave up after {took:.1f} s")
    assert status == 2 and out == "" and len(err.strip().splitlines()) == 1 and "is not a Dask scheduler" in err, err
    assert took < 15


# ------------------------------------------------------------------------------------------------
# the command line


@pytest.mark.parametrize(
    "argv, message",
    [
        (["sweep", "drawer-h"], "invalid choice"),
        (["sweep", "drawer-v", "--trials", "0"], "must be >= 1"),
        (["sweep", "mug", "--workers", "0"], "must be >= 1"),
        (["sweep", "mug", "--trials", "many"], "invalid int value"),
    ],
)
def test_cli_bad_arguments_exit_2_in_one_line(argv, message):
    status, out, err = run_cli(argv)
    assert status == 2 and out == ""
    assert message in err and len(err.strip().splitlines()) == 1


def test_cli_out_that_is_a_file_exits_2(tmp_path):
    target = tmp_path / "file.txt"
    target.write_text("x")
    status, out, err = run_cli(["sweep", "mug", "--out", str(target), "--json"])
    assert status == 2 and out == "" and err.strip() == f"sct-drake: error: --out '{target}' is a file, not a directory"
    with pytest.raises(OptionError) as error:
        run_sweep("mug", out=target, **quiet())
    assert isinstance(error.value, SctDrakeError) and str(target) in str(error.value)


def test_sweep_names_of_the_job_modules_are_importable_from_sweep():
    # the split into runner / trial_log / metrics / figures keeps the old import paths working
    from sct_drake.experiments import runner
    from sct_drake.experiments.table1 import figures, metrics, trial_log

    assert sweep.compute_metrics is metrics.compute_metrics and sweep.format_metrics is metrics.format_metrics
    assert sweep.valid_rows is metrics.valid_rows and sweep.PAPER_TABLE_I is metrics.PAPER_TABLE_I
    assert sweep.TrialLog is trial_log.TrialLog and sweep.complete_row is trial_log.complete_row
    assert sweep.parse_bool is trial_log.parse_bool
    assert sweep.write_plots is figures.write_plots and sweep.PLOT_NAMES is figures.PLOT_NAMES
    assert sweep.Progress is runner.Progress and sweep.MAX_POOL_RESTARTS == runner.MAX_POOL_RESTARTS


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"experiment": "drawer-h"}, "unknown experiment 'drawer-h'"),
        ({"n_trials": 0}, "--trials must be >= 1"),
        ({"workers": 0}, "--workers must be >= 1"),
        ({"seed": -1}, "--seed must be >= 0"),
    ],
)
def test_bad_options_raise_option_error(tmp_path, kwargs, message):
    arguments = {"experiment": "mug", "out": tmp_path, "specs": make_specs(2, "mug"), "trial_function": sweep_fakes.fake_trial}
    arguments.update(kwargs)
    with pytest.raises(OptionError, match=message):
        run_sweep(**arguments, **quiet())
    assert not (tmp_path / "trials.csv").exists()


def test_cli_out_holding_another_experiment_exits_2(tmp_path, monkeypatch):
    run_sweep("drawer-v", out=tmp_path, specs=make_specs(2), trial_function=sweep_fakes.fake_trial, plots=False, **quiet())
    monkeypatch.setattr(sweep, "default_trial_function", lambda: sweep_fakes.fake_trial)
    monkeypatch.setattr(sweep, "default_specs", lambda experiment, n, seed, **kwargs: make_specs(n, experiment))
    before = (tmp_path / "trials.csv").read_text()
    status, out, err = run_cli(["sweep", "mug", "--trials", "2", "--out", str(tmp_path), "--json"])
    assert status == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert err.startswith("sct-drake: error: ") and str(tmp_path / "trials.csv") in err and "'drawer-v' trials" in err
    status, out, err = run_cli(["sweep", "drawer-v", "--trials", "2", "--seed", "3", "--out", str(tmp_path)])
    assert status == 2 and out == "" and len(err.strip().splitlines()) == 1 and "--seed 0, not 3" in err
    assert (tmp_path / "trials.csv").read_text() == before  # refused before anything ran


@pytest.mark.parametrize("content", ["a,b,c\n1,2,3\n", None])
def test_cli_out_whose_trials_csv_is_no_sweep_csv_exits_2(tmp_path, monkeypatch, content):
    monkeypatch.setattr(sweep, "default_trial_function", lambda: sweep_fakes.fake_trial)
    monkeypatch.setattr(sweep, "default_specs", lambda experiment, n, seed, **kwargs: make_specs(n, experiment))
    csv_path = tmp_path / "trials.csv"
    if content is None:
        csv_path.mkdir()  # a directory where the CSV should be
    else:
        csv_path.write_text(content)
    status, out, err = run_cli(["sweep", "mug", "--out", str(tmp_path)])
    assert status == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert err.startswith(f"sct-drake: error: {csv_path}") and "another --out" in err


def test_cli_negative_seed_exits_2(tmp_path):
    status, out, err = run_cli(["sweep", "mug", "--seed", "-1", "--out", str(tmp_path)])
    assert status == 2 and out == "" and err.strip() == "sct-drake sweep: error: argument --seed: must be >= 0, got -1"


def test_cli_out_that_is_not_writable_exits_2(tmp_path):
    # A directory no one may write into: sysfs refuses new files to root too; elsewhere a
    # directory without write permission (for a user that is not root).
    locked = Path("/sys/kernel")
    if not locked.is_dir():
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o500)
    try:
        status, out, err = run_cli(["sweep", "mug", "--out", str(locked)])
    finally:
        if locked.is_relative_to(tmp_path):
            locked.chmod(0o700)
    assert status == 2 and out == "" and err.strip() == f"sct-drake: error: --out '{locked}': the directory is not writable"


def test_cli_scheduler_without_dask_exits_2(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # import fails as if not installed
    status, out, err = run_cli(["sweep", "mug", "--scheduler", "tcp://127.0.0.1:1", "--out", str(tmp_path)])
    assert status == 2 and out == "" and "pip install 'sct-drake[dask]'" in err and len(err.strip().splitlines()) == 1


def test_cli_json_with_fake_trials(tmp_path, monkeypatch):
    monkeypatch.setattr(sweep, "default_trial_function", lambda: sweep_fakes.fake_trial)
    monkeypatch.setattr(sweep, "default_specs", lambda experiment, n, seed, **kwargs: make_specs(n, experiment))
    status, out, err = run_cli(["sweep", "mug", "--trials", "6", "--workers", "2", "--out", str(tmp_path), "--json"])
    assert status == 0, err
    report = json.loads(out)
    assert {"trials", "failed", "accuracy", "recall", "precision", "out", "csv", "plots"} <= set(report)
    want = expected_metrics(range(6))
    assert (report["trials"], report["failed"], report["accuracy"], report["recall"], report["precision"]) == (
        6,
        want["failed"],
        want["accuracy"],
        want["recall"],
        want["precision"],
    )
    assert report["out"] == str(tmp_path) and Path(report["csv"]).exists() and all(Path(p).exists() for p in report["plots"])
    assert "sweep mug: 6 trials" in err and "[6/6]" in err
    status, out, err = run_cli(["sweep", "mug", "--trials", "6", "--out", str(tmp_path)])
    assert status == 0 and "Table I" in out and "Real robot" in out and "0.73" in out


@pytest.mark.slow
def test_real_drawer_v_sweep_of_4_trials_on_2_workers(tmp_path):
    command = [sys.executable, "-m", "sct_drake.cli", "sweep", "drawer-v", "--trials", "4", "--workers", "2", "--out", str(tmp_path), "--json"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=1200)
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout)
    assert report["specs"] >= 4 and report["complete"] and report["errors"] == []
    assert 0 <= report["failed"] <= report["trials"] and report["trials"] + report["invalid"] == report["specs"]
    for key in ("accuracy", "recall", "precision"):
        assert report[key] is None or 0.0 <= report[key] <= 1.0
    rows = read_rows(tmp_path)
    assert len(rows) == report["specs"] == len({row["trial_id"] for row in rows})
    required = {
        "trial_id",
        "experiment",
        "seed",
        "cell_x",
        "cell_y",
        "cell_z",
        "predicted_fail",
        "prediction_reason",
        "failed",
        "ground_truth_reason",
        "time_prediction_s",
        "time_simulation_s",
    }
    assert required <= set(rows[0])
    if report["trials"]:
        assert (tmp_path / "fig8_heatmaps.png").stat().st_size > 0
    # the drawn specs were cached: a resume with nothing left to run does not draw them again
    assert "drawing the trial specs" in done.stderr and (tmp_path / "specs-drawer-v-n4-seed0.json").exists()
    started = time.monotonic()
    again = subprocess.run(command, capture_output=True, text=True, timeout=600)
    took = time.monotonic() - started
    assert again.returncode == 0 and json.loads(again.stdout)["ran"] == 0, again.stderr[-3000:]
    assert "trial specs read from" in again.stderr and "drawing" not in again.stderr
    assert took < 10, took
