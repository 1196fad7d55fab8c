"""The threshold study of the layered verdicts: how precision, recall and time move with the margins.

``python -m sct_drake.experiments.table1.margins SWEEP_DIR [SWEEP_DIR ...] [--json]``, on finished sweeps'
output folders. Each trial's A1-A2 runs twice (:meth:`Margins.kinematic_only`,
:meth:`Margins.every_measured`), from which the verdict under any margins of
:data:`PENETRATIONS_M` x :data:`DEVIATIONS_M` follows; rows go to ``SWEEP_DIR/margins.jsonl``
(resumable). The sweeps are the *calibration set* (:func:`calibration_set`: their seeds, mismatch
level and driver, named in the report): margins chosen on them are to be reported on other seeds.
The method: docs/design-notes.md.
"""

from __future__ import annotations

import argparse
import csv
import glob
import json
import sys
import time
from pathlib import Path

import numpy as np

from sct_drake.experiments.table1.trial import TrialSpec, _scenario_for
from sct_drake.planning.connect import Reason
from sct_drake.planning.feasibility import Margins, check_feasibility, marginal

#: The grid of the summary (m).
PENETRATIONS_M = (0.0, 0.002, 0.005, 0.01, 0.02, 0.05)
DEVIATIONS_M = (0.0, 0.02, 0.03, 0.04, 0.06, 0.1)


def _specs(folder: Path) -> dict:
    files = sorted(glob.glob(str(folder / "specs-*.json")))
    if not files:
        raise SystemExit(f"{folder}: no specs-*.json (not the output folder of a sweep)")
    return {spec["trial_id"]: spec for spec in json.loads(Path(files[0]).read_text())["specs"]}


def _reason(reason) -> dict:
    return (
        {"kind": None, "measure": None, "detail": ""} if reason is None else {"kind": reason.kind, "measure": reason.measure, "detail": reason.detail}
    )


def study_trial(spec: TrialSpec, q_arm: np.ndarray) -> dict:
    """The two runs of one trial (docs/design-notes.md)."""
    from sct_drake.planning import PlanningSubsystem

    planner = PlanningSubsystem(_scenario_for(spec, q_arm))
    task = planner.tasks()[planner.default_task()]
    q_full = planner.model.plant.GetDefaultPositions()
    row = {}
    for name, margins in (("kinematic", Margins.kinematic_only()), ("confirmed", Margins.every_measured())):
        start = time.perf_counter()
        result = check_feasibility(planner.connector, task, q_full, margins=margins)
        row[name] = {"feasible": result.feasible, "decided_by": result.decided_by, "time_s": time.perf_counter() - start, **_reason(result.reason)}
    return row


def run_study(folder: Path, log=print) -> list[dict]:
    """Studies every valid trial of ``folder`` not yet in its ``margins.jsonl``; returns all rows."""
    specs = _specs(folder)
    out = folder / "margins.jsonl"
    rows = {}
    if out.exists():
        for line in out.read_text().splitlines():
            if line.strip():
                row = json.loads(line)
                rows[row["trial_id"]] = row
    with open(folder / "trials.csv", newline="") as handle:
        trials = [r for r in csv.DictReader(handle) if r["valid"] == "True"]
    with open(out, "a") as sink:
        for number, trial in enumerate(trials, 1):
            if trial["trial_id"] in rows:
                continue
            raw = specs[trial["trial_id"]]
            spec = TrialSpec(**{k: tuple(v) if isinstance(v, list) else v for k, v in raw.items()})
            row = {
                "trial_id": trial["trial_id"],
                "failed": trial["failed"] == "True",
                **study_trial(spec, np.array(json.loads(trial["start_configuration"]))),
            }
            sink.write(json.dumps(row) + "\n")
            sink.flush()
            rows[row["trial_id"]] = row
            log(f"{folder.name}: {number}/{len(trials)} {row['trial_id']}")
    return list(rows.values())


def verdict(row: dict, margins: Margins) -> tuple[bool, float, bool]:
    """(predicted to fail, prediction time, confirmed by the controller layer) under ``margins``."""
    kinematic, confirmed = row["kinematic"], row["confirmed"]
    refused_kinematically = not kinematic["feasible"] and kinematic["decided_by"] == "kinematic"
    if refused_kinematically and marginal(Reason(kinematic["kind"], kinematic["detail"], [], kinematic["measure"]), margins):
        return not confirmed["feasible"], confirmed["time_s"], True
    return not kinematic["feasible"], kinematic["time_s"], False


def summarize(rows: list[dict], *, penetrations=PENETRATIONS_M, deviations=DEVIATIONS_M) -> list[dict]:
    cells = []
    for penetration in penetrations:
        for deviation in deviations:
            margins = Margins(penetration, deviation)
            counts = {"TP": 0, "FP": 0, "TN": 0, "FN": 0}
            times, refusal_times, confirmed = [], [], 0
            for row in rows:
                fail, t, by_controller = verdict(row, margins)
                counts[("T" if fail == row["failed"] else "F") + ("P" if fail else "N")] += 1
                times.append(t)
                confirmed += by_controller
                if fail:
                    refusal_times.append(t)
            tp, fp, fn = counts["TP"], counts["FP"], counts["FN"]
            cells.append(
                {
                    "penetration_m": penetration,
                    "deviation_m": deviation,
                    **counts,
                    "precision": tp / (tp + fp) if tp + fp else None,
                    "recall": tp / (tp + fn) if tp + fn else None,
                    "confirmed_share": confirmed / len(rows) if rows else None,
                    "median_s": float(np.median(times)) if times else None,
                    "refusal_median_s": float(np.median(refusal_times)) if refusal_times else None,
                }
            )
    return cells


def format_cells(name: str, cells: list[dict]) -> str:
    lines = [f"{name}: penetration / deviation margins (m) -> confusion, precision, recall, confirmed share, median / refusal median (ms)"]
    for c in cells:
        lines.append(
            f"  {c['penetration_m']:5.3f} {c['deviation_m']:5.3f}  TP {c['TP']:3d} FP {c['FP']:3d} TN {c['TN']:3d} FN {c['FN']:3d}  "
            f"prec {c['precision'] or 0:.3f} rec {c['recall'] or 0:.3f}  confirmed {c['confirmed_share'] or 0:.2f}  "
            f"{(c['median_s'] or 0) * 1e3:6.1f} / {(c['refusal_median_s'] or 0) * 1e3:6.1f}"
        )
    return "\n".join(lines)


def calibration_set(folders) -> dict:
    """What a study's margins are chosen on: the sweeps' seeds, mismatch levels and drivers, read
    from their trial logs (a log without the column: mismatch none, the Automaton). A report of
    Table I should then come from seeds outside ``seeds``."""
    seeds, levels, drivers = set(), set(), set()
    for folder in folders:
        with open(Path(folder) / "trials.csv", newline="") as handle:
            for row in csv.DictReader(handle):
                seeds.add(int(row.get("sweep_seed") or 0))
                levels.add(row.get("mismatch") or "none")
                drivers.add(row.get("driver") or "automaton")
    return {"seeds": sorted(seeds), "mismatch": sorted(levels), "drivers": sorted(drivers)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sct_drake.experiments.table1.margins", description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path, help="output folders of finished sweeps")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    args = parser.parse_args(argv)
    for folder in args.folders:
        if not (folder / "trials.csv").is_file():
            print(f"error: {folder}: no trials.csv (not the output folder of a sweep)", file=sys.stderr)
            return 2
    report, every = {}, []
    for folder in args.folders:
        rows = run_study(folder, log=lambda message: print(message, file=sys.stderr))
        report[str(folder)] = summarize(rows)
        every.extend(rows)
    report["all"] = summarize(every)
    chosen_on = calibration_set(args.folders)
    if args.json:
        print(json.dumps(dict(report, calibration=chosen_on)))
    else:
        for name, cells in report.items():
            print(format_cells(name, cells))
        print(
            f"calibration set (margins chosen here; report Table I on other seeds): seeds {', '.join(map(str, chosen_on['seeds']))}, "
            f"mismatch {', '.join(chosen_on['mismatch'])}, driver {', '.join(chosen_on['drivers'])}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
