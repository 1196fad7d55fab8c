"""Constraint refinement, steps B3 and B4 of the paper (sec. V-B).

Step B3 grows a roadmap of TSR coordinate samples from b_entry (the entry of the one path A1-A2
found), each new sample connected from a feasible node and along its chain as in A2. Step B4 turns
the roadmap into B_ref: the box over the free rows that contains b_entry, has only feasible samples
at its limits and contains no infeasible sample, found by greedy cuts.
The growth and the cut rule: docs/design-notes.md.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from sct_drake.geometry.tsr import ANGLE_ROWS, TaskSpaceRegion
from sct_drake.planning.connect import Connector, Reason
from sct_drake.planning.feasibility import FeasibilityResult, allowed_contacts, connect_chain
from sct_drake.scene.tasks import Task

#: Neighbourhood of a new sample: metres on position rows, radians on angle rows.
POSITION_STEP_M = 0.03
ANGLE_STEP_RAD = 0.35
#: Largest refined region: metres on position rows, radians on angle rows (one full turn).
MAX_POSITION_SIZE_M = 0.30
MAX_ANGLE_SIZE_RAD = 2.0 * math.pi
#: A proposal closer than this (in steps) to an existing sample is skipped ...
MIN_SAMPLE_SPACING = 0.35
#: ... and a node whose proposals were skipped this many times is retired.
MAX_REJECTIONS_PER_NODE = 6
#: Coordinates closer than this are the same coordinate in B4.
_TOLERANCE = 1e-9


@dataclass
class RefinementSettings:
    """Bounds of the roadmap growth (the caller bounds samples and time) and its seed."""

    max_samples: int = 16
    max_time_s: float = math.inf
    seed: int = 0


@dataclass
class RoadmapSample:
    b: np.ndarray
    feasible: bool
    parent: int | None
    reason: Reason | None = None
    q_first: np.ndarray | None = None  # arm configuration at e^1 of this sample (feasible ones)
    poses: list | None = field(default=None, repr=False, compare=False)  # task.tsr.poses(b), kept for its children


@dataclass
class RefinementResult:
    refined_tsr: TaskSpaceRegion
    samples: list[RoadmapSample]
    time_s: float = 0.0
    free_rows: list[int] = field(default_factory=list)
    #: Where ``time_s`` went (``sct_drake.planning.phases``: ik, collision, rollout, map, other).
    phases_s: dict = field(default_factory=dict)

    @property
    def bounds(self) -> np.ndarray:
        return self.refined_tsr.bounds

    @property
    def feasible_samples(self) -> np.ndarray:
        return np.array([s.b for s in self.samples if s.feasible])

    @property
    def infeasible_samples(self) -> np.ndarray:
        return np.array([s.b for s in self.samples if not s.feasible]).reshape(-1, 6)


def sampling_steps(bounds: np.ndarray) -> np.ndarray:
    """The neighbourhood size of every row (0 on fixed rows)."""
    widths = bounds[:, 1] - bounds[:, 0]
    step = np.array([POSITION_STEP_M] * 3 + [ANGLE_STEP_RAD] * 3)
    return np.minimum(step, widths)


def max_region_bounds(bounds: np.ndarray, b_entry: np.ndarray) -> np.ndarray:
    """The template bounds, cut to the maximum region size centred on b_entry where wider."""
    size = np.array([MAX_POSITION_SIZE_M] * 3 + [MAX_ANGLE_SIZE_RAD] * 3)
    limited = bounds.copy()
    wide = (bounds[:, 1] - bounds[:, 0]) > size
    for row in np.flatnonzero(wide):
        low = np.clip(b_entry[row] - size[row] / 2, bounds[row, 0], bounds[row, 1] - size[row])
        limited[row] = [low, low + size[row]]
    return limited


def evaluate_sample(
    connector: Connector,
    task: Task,
    b_from: np.ndarray,
    q_from: np.ndarray,
    b: np.ndarray,
    *,
    poses_from: list | None = None,
    poses: list | None = None,
) -> tuple[bool, Reason | None, np.ndarray | None]:
    """Step B3's two connections: e^1 of ``b_from`` (arm at ``q_from``) to e^1 of ``b``, then b's
    chain; before any, the reachability map's shell (a via point of ``b`` it proves out of reach
    makes ``b`` infeasible: both connections would fail). ``poses_from``, ``poses``: the via-point
    poses of ``b_from`` and ``b`` if the caller has them."""
    poses = task.tsr.poses(b) if poses is None else poses
    for index, pose in enumerate(poses):
        reason = connector.beyond_map(pose.translation(), task.tolerances, what=f"the {task.template.via_points[index].name} via point")
        if reason is not None:
            return False, reason, None
    start = (task.tsr.poses(b_from) if poses_from is None else poses_from)[0]
    first = connector.connect(start, poses[0], q_from, allowed=allowed_contacts(connector, task, 0), tolerances=task.tolerances)
    if not first.success:
        return False, first.reason, None
    ok, _, reason, _, _ = connect_chain(connector, task, b, first.q_end, poses=poses)
    return ok, reason, first.q_end if ok else None


def grow_roadmap(connector: Connector, task: Task, feasibility: FeasibilityResult, settings: RefinementSettings) -> list[RoadmapSample]:
    """Step B3. Deterministic for a seed (the sample sequence depends only on the seed and the
    outcomes of the checks, which are deterministic)."""
    start = time.perf_counter()
    rng = np.random.default_rng(settings.seed)
    bounds = task.tsr.bounds
    steps = sampling_steps(bounds)
    free = np.flatnonzero(steps > 0)
    region = max_region_bounds(bounds, feasibility.b_entry)
    samples = [RoadmapSample(feasibility.b_entry.copy(), True, None, q_first=feasibility.q_entry)]
    if free.size == 0:
        return samples
    frontier = [0]
    rejections = {0: 0}
    scale = steps[free]
    while frontier and len(samples) < settings.max_samples + 1 and time.perf_counter() - start < settings.max_time_s:
        node = frontier[int(rng.integers(len(frontier)))]
        b = samples[node].b.copy()
        b[free] += rng.uniform(-1.0, 1.0, free.size) * scale
        b = np.clip(b, region[:, 0], region[:, 1])
        existing = np.array([s.b[free] for s in samples])
        if np.min(np.max(np.abs(existing - b[free]) / scale, axis=1)) < MIN_SAMPLE_SPACING:
            rejections[node] += 1
            if rejections[node] >= MAX_REJECTIONS_PER_NODE:
                frontier.remove(node)
            continue
        poses = task.tsr.poses(b)
        if samples[node].poses is None:
            samples[node].poses = task.tsr.poses(samples[node].b)
        ok, reason, q_first = evaluate_sample(connector, task, samples[node].b, samples[node].q_first, b, poses_from=samples[node].poses, poses=poses)
        samples.append(RoadmapSample(b, ok, node, reason, q_first, poses if ok else None))
        if ok:
            frontier.append(len(samples) - 1)
            rejections[len(samples) - 1] = 0
    return samples


def largest_box_without_infeasible(
    b_entry: np.ndarray, feasible: np.ndarray, infeasible: np.ndarray, free: np.ndarray, scale: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Step B4 on the free rows (see docs/design-notes.md for how "largest" is decided)."""
    entry = b_entry[free]
    points = feasible[:, free]
    bad = infeasible[:, free] if infeasible.size else np.zeros((0, free.size))

    def tighten(lo, hi):
        keep = np.all((points >= lo - _TOLERANCE) & (points <= hi + _TOLERANCE), axis=1)
        kept = points[keep]
        return kept.min(axis=0), kept.max(axis=0), int(keep.sum())

    lo, hi, _ = tighten(points.min(axis=0), points.max(axis=0))
    while True:
        inside = np.flatnonzero(np.all((bad >= lo - _TOLERANCE) & (bad <= hi + _TOLERANCE), axis=1)) if len(bad) else []
        if len(inside) == 0:
            return lo, hi
        best = None
        for index in inside:
            p = bad[index]
            for d in range(free.size):
                new_lo, new_hi = lo.copy(), hi.copy()
                if p[d] > entry[d] + _TOLERANCE:
                    candidates = points[(points[:, d] < p[d] - _TOLERANCE) & (points[:, d] >= lo[d] - _TOLERANCE), d]
                    if candidates.size == 0:
                        continue
                    new_hi[d] = candidates.max()
                elif p[d] < entry[d] - _TOLERANCE:
                    candidates = points[(points[:, d] > p[d] + _TOLERANCE) & (points[:, d] <= hi[d] + _TOLERANCE), d]
                    if candidates.size == 0:
                        continue
                    new_lo[d] = candidates.min()
                else:
                    continue
                t_lo, t_hi, count = tighten(new_lo, new_hi)
                score = (float(np.sum((t_hi - t_lo) / scale)), count)
                if best is None or score > best[0]:
                    best = (score, t_lo, t_hi)
        if best is None:  # an infeasible sample at b_entry itself on every free row: keep the point
            return entry.copy(), entry.copy()
        lo, hi = best[1], best[2]


def refine(connector: Connector, task: Task, feasibility: FeasibilityResult, settings: RefinementSettings | None = None) -> RefinementResult:
    """Steps B3-B4: the refined TSR S*_ref = {T_w^0, B_ref ⊆ B, offsets} (eq. 9)."""
    settings = settings or RefinementSettings()
    if not feasibility.feasible:
        raise ValueError("refinement needs a feasible task (steps A1-A2 succeeded)")
    start = time.perf_counter()
    phases_before = connector.times.snapshot()
    samples = grow_roadmap(connector, task, feasibility, settings)
    bounds = task.tsr.bounds
    steps = sampling_steps(bounds)
    free = np.flatnonzero(steps > 0)
    refined_bounds = bounds.copy()
    if free.size:
        feasible = np.array([s.b for s in samples if s.feasible])
        infeasible = np.array([s.b for s in samples if not s.feasible]).reshape(-1, 6)
        lo, hi = largest_box_without_infeasible(feasibility.b_entry, feasible, infeasible, free, steps[free])
        refined_bounds[free, 0] = np.maximum(lo, bounds[free, 0])
        refined_bounds[free, 1] = np.minimum(hi, bounds[free, 1])
    refined = task.tsr.refined(refined_bounds)
    elapsed = time.perf_counter() - start
    return RefinementResult(refined, samples, elapsed, list(free), connector.times.since(phases_before, elapsed))


__all__ = [
    "ANGLE_ROWS",
    "RefinementResult",
    "RefinementSettings",
    "RoadmapSample",
    "evaluate_sample",
    "grow_roadmap",
    "largest_box_without_infeasible",
    "refine",
]
