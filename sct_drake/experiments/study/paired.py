"""Paired, cluster-aware statistics of the study: the exact McNemar test of paired success
differences and a percentile bootstrap that resamples the clusters (the starts: every condition of
a start shares its user, seed and budget) for intervals of differences of rates and of medians.
"""

from __future__ import annotations

import math

import numpy as np

#: Bootstrap resamples (percentile intervals).
BOOTSTRAP = 2000


def mcnemar_exact(b: int, c: int) -> float:
    """The two-sided exact McNemar p-value of ``b`` and ``c`` discordant pairs (first condition
    only, second only): ``min(1, 2 P(X <= min(b, c)))`` for X ~ Binomial(b + c, 1/2); 1 without
    discordant pairs."""
    n = int(b) + int(c)
    if n == 0:
        return 1.0
    k = min(int(b), int(c))
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
    return float(min(1.0, 2.0 * tail))


def discordant(pairs: list[tuple[bool, bool]]) -> tuple[int, int]:
    """``(b, c)``: pairs where only the first, only the second succeeded."""
    b = sum(1 for x, y in pairs if x and not y)
    c = sum(1 for x, y in pairs if y and not x)
    return b, c


def cluster_bootstrap(clusters: list[list], statistic, *, seed: int = 0, resamples: int = BOOTSTRAP) -> tuple[float, float] | None:
    """The 95% percentile interval of ``statistic(items)`` over resamples of whole clusters
    (``clusters``: lists of items; a resample draws as many clusters with replacement and
    concatenates their items). None without clusters or when the statistic is undefined."""
    clusters = [c for c in clusters if c]
    if not clusters:
        return None
    rng = np.random.default_rng([int(seed), len(clusters), resamples])
    values = []
    for _ in range(resamples):
        picked = rng.integers(0, len(clusters), len(clusters))
        value = statistic([item for i in picked for item in clusters[i]])
        if value is not None and math.isfinite(value):
            values.append(value)
    if not values:
        return None
    low, high = np.percentile(values, [2.5, 97.5])
    return float(low), float(high)


def paired_difference(pairs_by_cluster: list[list[tuple[bool, bool]]], *, seed: int = 0) -> dict:
    """The paired success difference ``p1 - p2`` with its cluster-bootstrap interval
    (``diff_ci``), the discordant counts and the exact McNemar p-value (``mcnemar_p``)."""
    pairs = [pair for cluster in pairs_by_cluster for pair in cluster]
    if not pairs:
        return {"n_pairs": 0, "clusters": 0, "diff": None, "diff_ci": None, "discordant": [0, 0], "mcnemar_p": None}
    b, c = discordant(pairs)

    def diff(items):
        return (sum(x for x, _ in items) - sum(y for _, y in items)) / len(items) if items else None

    return {
        "n_pairs": len(pairs),
        "clusters": len([c_ for c_ in pairs_by_cluster if c_]),
        "diff": diff(pairs),
        "diff_ci": list(cluster_bootstrap(pairs_by_cluster, diff, seed=seed) or []) or None,
        "discordant": [b, c],
        "mcnemar_p": mcnemar_exact(b, c),
    }


def median_ci(values_by_cluster: list[list[float]], *, seed: int = 0) -> tuple[float | None, list | None]:
    """The median of the finite values and its cluster-bootstrap interval."""
    clusters = [[v for v in c if v is not None and math.isfinite(v)] for c in values_by_cluster]
    flat = [v for c in clusters for v in c]
    if not flat:
        return None, None
    interval = cluster_bootstrap(clusters, lambda items: float(np.median(items)) if items else None, seed=seed)
    return float(np.median(flat)), list(interval) if interval else None
