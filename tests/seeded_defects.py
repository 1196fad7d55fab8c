"""Seeded defects: each is applied, one at a time, to a copy of the repository, and the default
test suite (``python -m pytest``, slow tests excluded) must fail on it.

    python tests/seeded_defects.py            # all six, one after the other
    python tests/seeded_defects.py damping    # those whose name contains "damping"

A defect is a text replacement in one file of the package; the script refuses to run one whose
text is not found exactly once (the code moved on: update the defect). Each copy runs the suite
with ``-x`` (it stops at the first failure, which it reports) and with the copy first on
``PYTHONPATH``, so the mutated package is the one imported. Exit status 0 when every defect
failed the suite, 1 when one passed it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parent.parent

#: name -> (file, text, replacement).
DEFECTS = {
    "planner_ignores_collisions": (
        "sct_drake/planning/model.py",
        "        if not query.HasCollisions():\n            return []",
        "        if True:\n            return []",
    ),
    "refinement_skipped": (
        "sct_drake/planning/refinement.py",
        "    refined = task.tsr.refined(refined_bounds)",
        "    refined = task.tsr.refined(bounds)",
    ),
    "activation_without_a_check": (
        "sct_drake/systems/shared_control.py",
        '            if self.activation == "always":  # ground truth of the evaluation: A1-A2 only predicts',
        "            if True:  # seeded defect: every task activated, its check only a prediction",
    ),
    "joystick_dead_zone_ignored": (
        "sct_drake/systems/joystick.py",
        "    axes, _ = checked_axes(axes)\n    scale = 1.0 - dead_zone",
        "    axes, _ = checked_axes(axes)\n    dead_zone = 0.0\n    scale = 1.0 - dead_zone",
    ),
    "tsr_upper_bound_dropped": (
        "sct_drake/geometry/tsr.py",
        "        return bool(np.all((b >= self._lower - tolerance) & (b <= self._upper + tolerance)))",
        "        return bool(np.all(b >= self._lower - tolerance))",
    ),
    "damping_sign_flipped": (
        "sct_drake/control/impedance.py",
        "            tau_feedback = null_projector @ (posture_torque - gains.null_space_damping * v_arm) - S @ v_arm",
        "            tau_feedback = null_projector @ (posture_torque - gains.null_space_damping * v_arm) + S @ v_arm",
    ),
}


def tracked_files() -> list[str]:
    result = subprocess.run(["git", "ls-files"], cwd=REPOSITORY, capture_output=True, text=True, check=True)
    return result.stdout.splitlines()


def copy_with(defect: str) -> Path:
    """A copy of the tracked files of the repository with ``defect`` applied."""
    path, text, replacement = DEFECTS[defect]
    source = (REPOSITORY / path).read_text()
    if source.count(text) != 1:
        raise SystemExit(f"seeded defect '{defect}': its text is found {source.count(text)} times in {path} (expected once)")
    root = Path(tempfile.mkdtemp(prefix=f"defect-{defect}-"))
    for name in tracked_files():
        target = root / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPOSITORY / name, target)
    (root / path).write_text(source.replace(text, replacement))
    return root


def run_suite(root: Path) -> tuple[bool, str, float]:
    """(failed, the first failure's line, seconds) of the default suite in ``root``."""
    environment = dict(os.environ, PYTHONPATH=str(root) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    start = time.perf_counter()
    result = subprocess.run(
        [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider"], cwd=root, env=environment, capture_output=True, text=True
    )
    failed_lines = [line for line in result.stdout.splitlines() if line.startswith(("FAILED", "ERROR"))]
    last_lines = result.stdout.strip().splitlines()[-1:]
    first = failed_lines[0] if failed_lines else (last_lines[0] if last_lines else "")
    return result.returncode != 0, first, time.perf_counter() - start


def main(argv: list[str]) -> int:
    chosen = [name for name in DEFECTS if not argv or any(word in name for word in argv)]
    if not chosen:
        print(f"no seeded defect matches {argv}; known: {', '.join(DEFECTS)}", file=sys.stderr)
        return 2
    survivors = []
    for name in chosen:
        root = copy_with(name)
        try:
            failed, first, seconds = run_suite(root)
        finally:
            shutil.rmtree(root, ignore_errors=True)
        print(f"{name}: {'caught' if failed else 'NOT CAUGHT'} in {seconds:.0f} s: {first}", flush=True)
        if not failed:
            survivors.append(name)
    return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
