"""A bounded minimizer for small batched problems: projected, damped Newton with finite differences.

Used by :meth:`sct_drake.geometry.tsr.TaskSpaceRegion.closest` (the entry pose of step A1, paper sec. V-A)
to minimize the squared first-pose distance over a TSR's free coordinates from several starts in
one numpy batch. Gradient and Hessian come from finite differences; the step solves
``(H + mu I) delta = -g`` with Levenberg-Marquardt damping, bounds held by projection.
The method and why it is not Gauss-Newton: docs/design-notes.md. Pure numpy.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sct_drake.geometry.so3 import TWO_PI

MAX_ITERATIONS = 100
FINITE_DIFFERENCE_STEP = 1e-6  # central differences for the gradient
SECOND_DIFFERENCE_STEP = 1e-4  # second differences for the Hessian


def minimize_bounded(
    cost_function: Callable[[np.ndarray], np.ndarray],
    starts: np.ndarray,
    lower_all: np.ndarray,
    upper_all: np.ndarray,
    free: np.ndarray,
    periodic: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Minimizes ``cost_function`` (a (k, d) batch of points -> (k,) costs) from each row of ``starts``.

    Only the columns ``free`` move, inside ``[lower_all, upper_all]``; ``periodic`` (one flag per
    free column) marks the columns that wrap into ``[lower, lower + 2 pi)`` instead of stopping at
    a bound. Returns ``(points, costs)`` per start.
    """
    n = free.size
    b = np.clip(np.array(starts, dtype=float), lower_all, upper_all)
    lower, upper = lower_all[free], upper_all[free]
    cost = cost_function(b)
    damping = np.full(b.shape[0], 1e-3)
    running = np.full(b.shape[0], bool(np.min(cost) >= 1e-24)) & (cost >= 1e-30)
    identity = np.eye(n)
    # Perturbations of the free coordinates, evaluated in one batch per iteration:
    # +-h1 e_i (gradient), +-h2 e_i and h2 (e_i + e_j) for i < j (Hessian).
    h1, h2 = FINITE_DIFFERENCE_STEP, SECOND_DIFFERENCE_STEP
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    perturbations = np.concatenate(
        [h1 * identity, -h1 * identity, h2 * identity, -h2 * identity] + [h2 * (identity[i] + identity[j])[None, :] for i, j in pairs]
    )
    num_perturbations = perturbations.shape[0]
    pair_i = np.array([i for i, _ in pairs], dtype=int)
    pair_j = np.array([j for _, j in pairs], dtype=int)
    for _ in range(MAX_ITERATIONS):
        indices = np.flatnonzero(running)
        if indices.size == 0:
            break
        count = indices.size
        b_running = b[indices]
        c0 = cost[indices]
        perturbed = np.repeat(b_running, num_perturbations, axis=0)
        perturbed[:, free] += np.tile(perturbations, (count, 1))
        c = cost_function(perturbed).reshape(count, num_perturbations)
        c_plus1, c_minus1 = c[:, :n], c[:, n : 2 * n]
        c_plus2, c_minus2 = c[:, 2 * n : 3 * n], c[:, 3 * n : 4 * n]
        c_pairs = c[:, 4 * n :]
        gradient = (c_plus1 - c_minus1) / (2.0 * h1)
        hessian = np.zeros((count, n, n))
        hessian[:, np.arange(n), np.arange(n)] = (c_plus2 + c_minus2 - 2.0 * c0[:, None]) / h2**2
        if pairs:
            mixed = (c_pairs - c_plus2[:, pair_i] - c_plus2[:, pair_j] + c0[:, None]) / h2**2
            hessian[:, pair_i, pair_j] = mixed
            hessian[:, pair_j, pair_i] = mixed
        at_lower = (b_running[:, free] <= lower + 1e-12) & ~periodic
        at_upper = (b_running[:, free] >= upper - 1e-12) & ~periodic
        held = (at_lower & (gradient > 0.0)) | (at_upper & (gradient < 0.0))
        gradient = np.where(held, 0.0, gradient)
        hessian = np.where(held[:, :, None] | held[:, None, :], 0.0, hessian) + held[:, :, None] * identity
        smallest_eigenvalue = np.linalg.eigvalsh(hessian)[:, 0]
        scale = np.mean(np.abs(np.einsum("kvv->kv", hessian)), axis=1) + 1e-12
        shift = np.maximum(0.0, -1.5 * smallest_eigenvalue) + damping[indices] * scale
        delta = np.linalg.solve(hessian + shift[:, None, None] * identity, -gradient[:, :, None])[:, :, 0]
        delta = np.where(held, 0.0, delta)
        candidate = b_running.copy()
        candidate[:, free] = _into_bounds(b_running[:, free] + delta, lower, upper, periodic)
        candidate_cost = cost_function(candidate)
        improved = candidate_cost < c0
        change = np.max(np.abs(candidate - b_running), axis=1)
        relative_gain = (c0 - candidate_cost) / np.maximum(c0, 1e-300)
        accepted = indices[improved]
        b[accepted] = candidate[improved]
        cost[accepted] = candidate_cost[improved]
        damping[indices] = np.where(improved, np.maximum(damping[indices] / 10.0, 1e-9), damping[indices] * 10.0)
        # Done when the (projected) step has become negligible or the model promises less than the
        # round-off of c (whether or not round-off let the step lower c), when c stops decreasing
        # in relative terms, or when stuck.
        predicted_decrease = -(np.einsum("kv,kv->k", gradient, delta) + 0.5 * np.einsum("kv,kvw,kw->k", delta, hessian, delta))
        at_noise_floor = predicted_decrease <= 1e-13 * np.maximum(c0, 1e-30)
        stationary = (change < 1e-11) | at_noise_floor | (np.max(np.abs(gradient), axis=1) < 1e-15)
        converged = improved & ((relative_gain < 1e-12) | (candidate_cost < 1e-30))
        stuck = ~improved & (damping[indices] > 1e10)
        running[indices[stationary | converged | stuck]] = False
        if np.min(cost) < 1e-24:  # a start has reached the pose exactly: that is the global minimum
            break
    return b, cost


def _into_bounds(values: np.ndarray, lower: np.ndarray, upper: np.ndarray, periodic: np.ndarray) -> np.ndarray:
    """Clamp ``values`` (k, n) into ``[lower, upper]``; periodic columns wrap into ``[lower, lower + 2 pi)``."""
    wrapped = np.where(periodic, lower + np.mod(values - lower, TWO_PI), values)
    return np.clip(wrapped, lower, upper)
