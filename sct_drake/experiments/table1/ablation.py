"""Which mismatch parameter changes a trial's ground truth: one parameter at a time.

``python -m sct_drake.experiments.table1.ablation NOMINAL_DIR MISMATCH_DIR [--workers K] [--json]``
on two finished sweeps of the same trials (the same ``--seed``; ``NOMINAL_DIR`` at ``--mismatch
none``, ``MISMATCH_DIR`` at a level). Every trial whose ground truth differs between them is run
again once per parameter of that level, with that parameter alone at the level's value and every
other one at zero (the same per-trial seed, so the same draw); the report counts, per parameter,
the trials whose changed ground truth it reproduces alone. Rows go to
``MISMATCH_DIR/ablation.jsonl`` (resumed).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import csv
import json
import multiprocessing
import sys
from pathlib import Path

from sct_drake.experiments.table1.trial import TrialSpec, run_trial
from sct_drake.experiments.table1.trial_log import parse_bool
from sct_drake.scene.mismatch import PARAMETERS, Mismatch, parameters


def _rows(folder: Path) -> dict:
    with open(folder / "trials.csv", newline="") as handle:
        return {row["trial_id"]: row for row in csv.DictReader(handle)}


def _specs(folder: Path) -> dict:
    files = sorted(folder.glob("specs-*.json"))
    if not files:
        raise SystemExit(f"{folder}: no specs-*.json (not the output folder of a sweep)")
    raw = json.loads(files[0].read_text())["specs"]
    return {s["trial_id"]: TrialSpec(**{k: tuple(v) if isinstance(v, list) else v for k, v in s.items()}) for s in raw}


def changed_trials(nominal: dict, mismatched: dict) -> list[str]:
    """The trial ids whose ground truth (``failed``) differs between the two sweeps' rows."""
    return sorted(k for k in mismatched if k in nominal and parse_bool(nominal[k]["failed"]) != parse_bool(mismatched[k]["failed"]))


def single_parameter(level: str, name: str) -> Mismatch:
    """The block with only ``name`` at ``level``'s value (every other parameter zero)."""
    values = {other: 0 for other in PARAMETERS}
    values[name] = parameters(Mismatch(level=level))[name]
    return Mismatch(level="none", **values)


def _run(job) -> dict:
    spec, level, name = job
    row = run_trial(spec, single_parameter(level, name))
    return {"trial_id": spec.trial_id, "parameter": name, "failed": bool(parse_bool(row["failed"])), "reason": row["ground_truth_reason"]}


def run_ablation(nominal_dir: Path, mismatch_dir: Path, workers: int = 1, log=print) -> dict:
    """The ablation of the trials whose ground truth the mismatch changed (module docstring)."""
    nominal, mismatched = _rows(nominal_dir), _rows(mismatch_dir)
    level = next(iter(mismatched.values())).get("mismatch", "none")
    specs = _specs(mismatch_dir)
    changed = changed_trials(nominal, mismatched)
    out = mismatch_dir / "ablation.jsonl"
    done = {}
    if out.exists():
        for line in out.read_text().splitlines():
            if line.strip():
                row = json.loads(line)
                done[(row["trial_id"], row["parameter"])] = row
    jobs = [(specs[k], level, name) for k in changed for name in PARAMETERS if (k, name) not in done and parameters(Mismatch(level=level))[name]]
    with open(out, "a") as sink, cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        for number, row in enumerate(pool.map(_run, jobs), 1):
            sink.write(json.dumps(row) + "\n")
            sink.flush()
            done[(row["trial_id"], row["parameter"])] = row
            log(f"ablation: {number}/{len(jobs)} {row['trial_id']} {row['parameter']}: failed {row['failed']}")
    trials = []
    for k in changed:
        target = bool(parse_bool(mismatched[k]["failed"]))
        alone = sorted(name for name in PARAMETERS if (k, name) in done and done[(k, name)]["failed"] == target)
        trials.append(
            {
                "trial_id": k,
                "nominal_failed": bool(parse_bool(nominal[k]["failed"])),
                "mismatch_failed": target,
                "predicted_fail": bool(parse_bool(mismatched[k]["predicted_fail"])),
                "reproduced_by": alone,
                "nominal_reason": nominal[k]["ground_truth_reason"],
                "mismatch_reason": mismatched[k]["ground_truth_reason"],
            }
        )
    counts = {name: sum(name in t["reproduced_by"] for t in trials) for name in PARAMETERS}
    return {
        "level": level,
        "changed": len(changed),
        "by_parameter": counts,
        "by_none_alone": sum(not t["reproduced_by"] for t in trials),
        "trials": trials,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sct_drake.experiments.table1.ablation", description=__doc__.splitlines()[0])
    parser.add_argument("nominal", type=Path, help="the sweep at --mismatch none")
    parser.add_argument("mismatched", type=Path, help="the sweep of the same trials at a mismatch level")
    parser.add_argument("--workers", type=int, default=1, help="worker processes (default: %(default)s)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    args = parser.parse_args(argv)
    for folder in (args.nominal, args.mismatched):
        if not (folder / "trials.csv").is_file():
            print(f"error: {folder}: no trials.csv (not the output folder of a sweep)", file=sys.stderr)
            return 2
    report = run_ablation(args.nominal, args.mismatched, max(1, args.workers), log=lambda message: print(message, file=sys.stderr))
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"{report['changed']} trials changed their ground truth at {report['level']}; reproduced alone by:")
        for name, count in report["by_parameter"].items():
            print(f"  {name}: {count}")
        print(f"  by no parameter alone: {report['by_none_alone']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
