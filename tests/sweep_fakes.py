"""Fast fake trials for tests/experiments/test_sweep.py, importable by the sweep's spawned worker processes.

``python tests/sweep_fakes.py OUT N`` runs a sweep of N slow fake trials into OUT on two workers
(the test kills it with a signal part-way through).
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class FakeSpec:
    """Duck-types sct_drake.experiments.table1.trial.TrialSpec (plus test knobs)."""

    experiment: str
    trial_id: str
    seed: int
    scenario: str
    object_xyz: tuple
    cell: tuple
    start: str = ""
    activation_offset: tuple = ()
    marker: str = ""  # crash_once_trial: a file path; the trial crashes its worker if it does not exist
    sleep_s: float = 0.0


def outcome(k: int) -> tuple[bool, bool]:
    """(predicted_fail, failed) of fake trial k."""
    return k % 4 != 0, k % 3 != 0


def make_specs(n: int, experiment: str = "drawer-v", sleep_s: float = 0.0, marker: str = "") -> list[FakeSpec]:
    specs = []
    for k in range(n):
        if experiment == "drawer-v":
            x = (0.0, -0.15)[k % 2]
            y = (0.05, 0.2, 0.35)[(k // 2) % 3]
            z = (0.4, 0.5)[(k // 6) % 2]
            specs.append(
                FakeSpec(
                    "drawer-v", f"x{x:.2f}_y{y:.2f}_z{z:.2f}_k{k}", 100 + k, "drawer_v", (x, y + 0.1, z), (x, y, z), marker=marker, sleep_s=sleep_s
                )
            )
        else:
            start = ("near_limit", "good")[k % 2]
            offset = (0.01 * (k % 5) - 0.02, 0.015 * ((k // 5) % 4) - 0.02, 0.0)
            specs.append(
                FakeSpec(
                    "mug",
                    f"{start}_k{k}",
                    100 + k,
                    "mug_table",
                    (0.6, -0.2, 0.75),
                    (0.6, -0.2, 0.75),
                    start=start,
                    activation_offset=offset,
                    marker=marker,
                    sleep_s=sleep_s,
                )
            )
    return specs


def _k(spec) -> int:
    return int(spec.trial_id.rsplit("k", 1)[1])


def fake_trial(spec) -> dict:
    if spec.sleep_s:
        time.sleep(spec.sleep_s)
    predicted, failed = outcome(_k(spec))
    return {
        "trial_id": spec.trial_id,
        "experiment": spec.experiment,
        "seed": spec.seed,
        "predicted_fail": predicted,
        "prediction_reason": "joint_limit" if predicted else "",
        "failed": failed,
        "ground_truth_reason": "unreached transition" if failed else "",
        "time_prediction_s": 0.01,
        "time_simulation_s": 0.02,
        "note": 'a "quoted", comma-laden\nvalue',
        "pid": os.getpid(),
    }


def spec_trial(spec) -> dict:
    """A fast fake of run_trial for real TrialSpecs (the outcome from the spec's seed)."""
    predicted, failed = outcome(int(spec.seed))
    return {"trial_id": spec.trial_id, "experiment": spec.experiment, "seed": spec.seed, "predicted_fail": predicted, "failed": failed}


def interrupting_trial(spec) -> dict:
    """Ctrl-C inside the trial of k = 5."""
    if _k(spec) == 5:
        raise KeyboardInterrupt
    return fake_trial(spec)


def raising_trial(spec) -> dict:
    if _k(spec) == 2:
        raise RuntimeError("boom")
    return fake_trial(spec)


def bad_row_trial(spec) -> dict:
    row = fake_trial(spec)
    if _k(spec) == 1:
        del row["failed"]
    return row


def crash_once_trial(spec) -> dict:
    """Kills its worker process (no Python exception) on k = 3, the first time only."""
    if _k(spec) == 3 and not Path(spec.marker).exists():
        Path(spec.marker).write_text("crashed")
        os._exit(3)
    return fake_trial(spec)


if __name__ == "__main__":
    from sweep_fakes import fake_trial, make_specs  # by module name, as the workers import it

    from sct_drake.experiments.table1.sweep import run_sweep

    out, n = sys.argv[1], int(sys.argv[2])
    try:
        run_sweep("drawer-v", workers=2, out=out, specs=make_specs(n, sleep_s=0.15), trial_function=fake_trial, plots=False)
    except KeyboardInterrupt:
        sys.exit(130)
