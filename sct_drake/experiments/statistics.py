"""Small statistics of the experiments: timing cells, medians, ratios, counts (plain numpy)."""

from __future__ import annotations

import math

import numpy as np


def summarize(times, *, target_n: int | None = None) -> dict:
    """A cell: mean, sample std, median, n (and min, max; ``short`` if n < ``target_n``)."""
    values = np.asarray([t for t in times], dtype=float)
    n = int(values.size)
    cell = {
        "mean_s": float(values.mean()) if n else None,
        "std_s": (float(values.std(ddof=1)) if n > 1 else 0.0) if n else None,
        "median_s": float(np.median(values)) if n else None,
        "n": n,
        "min_s": float(values.min()) if n else None,
        "max_s": float(values.max()) if n else None,
    }
    if target_n is not None:
        cell["target_n"] = int(target_n)
        cell["short"] = n < target_n
    return cell


def median(values) -> float | None:
    """The median of the finite values (None and NaN skipped); None if there are none."""
    values = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.median(values)) if values else None


def ratio(a: float | None, b: float | None) -> float | None:
    """``a / b``, or None if either is missing or ``b`` is zero."""
    return a / b if a is not None and b else None


def counts(values) -> dict:
    """How often each value occurs, keyed by its string, in key order."""
    tally: dict = {}
    for value in values:
        tally[str(value)] = tally.get(str(value), 0) + 1
    return dict(sorted(tally.items()))


#: The normal quantile of a two-sided 95 % interval.
Z_95 = 1.959963984540054


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float] | None:
    """The Wilson score interval of a binomial proportion ``successes / n`` (two-sided, ``z`` the
    normal quantile; 95 % by default); None for ``n = 0``. Always within [0, 1] and containing the
    proportion, unlike the normal (Wald) interval."""
    if n <= 0:
        return None
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be in 0..{n}, got {successes}")
    p = successes / n
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4 * n * n)) / denominator
    # The exact ends at 0 and n successes (0 and 1), kept against rounding.
    low = 0.0 if successes == 0 else min(p, max(0.0, centre - half))
    high = 1.0 if successes == n else max(p, min(1.0, centre + half))
    return low, high


__all__ = ["counts", "median", "ratio", "summarize", "wilson_interval"]
