"""The study's starts: bench draws (sec. VI-C) classified by A1-A2, each moved back outside the
task's activation distance, so that the user drives into it.

A bench draw is an activation pose 2-12 cm before an entry of the region (inside the activation
distance). :func:`far_start` moves its EE back along the line from the nearest entry through it
until the pose lies :data:`OUTSIDE_MARGIN_M` beyond the activation distance, with the draw's
orientation, by a collision-free IK seeded at the draw. The start's type (feasible / infeasible)
is the A1-A2 verdict at the draw: the pose the user's approach passes through. The A1-A2 check's
wall time at the draw is measured here, once per start, and charged in simulated time to every
check of the start's trials (so that a trial is a pure function of its spec).
"""

from __future__ import annotations

import time

import numpy as np
from pydrake.math import RigidTransform

#: The far start lies this far (pose metric, m) beyond the activation distance.
OUTSIDE_MARGIN_M = 0.05
#: How far back (m) the far start may be moved at most, in steps of FAR_STEP_M.
FAR_MAX_M, FAR_STEP_M = 0.45, 0.03
MAX_DRAWS_PER_START = 40


def far_start(bench, q_arm: np.ndarray) -> tuple[np.ndarray, float] | None:
    """``(q_arm of the far start, its pose distance to the region)`` or None (no valid IK)."""
    from sct_drake.planning.ik import solve_ik

    model, task = bench.model, bench.task
    q_full = bench.full_configuration(q_arm)
    model.set_positions(q_full)
    X = model.handles.end_effector_frame.CalcPoseInWorld(model.plant_context)
    entry = task.tsr.poses(task.tsr.closest(X))[0]
    away = X.translation() - entry.translation()
    norm = float(np.linalg.norm(away))
    away = away / norm if norm > 1e-9 else -X.rotation().matrix()[:, 2]
    wanted = task.template.activation_distance + OUTSIDE_MARGIN_M
    connector = bench.planner.connector
    for back in np.arange(FAR_STEP_M, FAR_MAX_M + 1e-9, FAR_STEP_M):
        X_far = RigidTransform(X.rotation(), X.translation() + back * away)
        distance = task.tsr.distance(X_far)
        if distance < wanted:
            continue
        model.set_positions(bench.q_default)
        q_far = solve_ik(model, X_far, np.asarray(q_arm), collision_free=True)
        if q_far is None:
            continue
        connector.set_configuration(bench.full_configuration(q_far))
        if connector.check_configuration(q_far) is None:
            return np.asarray(q_far, dtype=float), float(distance)
    return None


def draw_starts(task: str, n: int, seed: int, log=print) -> list[dict]:
    """The first ``n`` feasible and ``n`` infeasible valid bench draws of ``task`` that have a far start."""
    from sct_drake.experiments.table2.bench import TASKS, TaskBench

    bench = TaskBench(TASKS[task])
    found = {True: [], False: []}
    for draws, draw in enumerate(bench.draws(seed), start=1):
        if draws > MAX_DRAWS_PER_START * 2 * n or all(len(v) >= n for v in found.values()):
            break
        if draw.q_arm is None:
            continue
        started = time.perf_counter()
        trial = bench.run_trial(draw, classify_only=True)
        latency = time.perf_counter() - started
        if not trial.start_valid or len(found[trial.feasible]) >= n:
            continue
        far = far_start(bench, draw.q_arm)
        if far is None:
            continue
        kind = "feasible" if trial.feasible else "infeasible"
        found[trial.feasible].append(
            {
                "start": f"{kind}_{len(found[trial.feasible])}",
                "feasible": bool(trial.feasible),
                "draw": draw.index,
                "q_arm": [float(v) for v in far[0]],
                "q_draw": [float(v) for v in draw.q_arm],
                "start_distance_m": far[1],
                "check_latency_s": float(trial.timing_s.get("feasibility") or latency),
                "failed_step": trial.failed_step,
                "reason": trial.reason_kind,
            }
        )
    for kind, starts in found.items():
        if len(starts) < n:
            log(f"study: {task}: only {len(starts)} {'feasible' if kind else 'infeasible'} starts of {n} in the draws")
    return found[True] + found[False]
