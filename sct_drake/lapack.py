"""LAPACK's solve, inverse and determinant for small float matrices, without numpy's wrappers.

``np.linalg.solve``, ``inv`` and ``det`` check their arguments, find a common type and set an
error state around the same gufuncs (``numpy.linalg._umath_linalg``) called here with the float
signature: the results are bit for bit the same, the Python around them a few microseconds
shorter. The loops that call them (the impedance law every control period, the IK's and the
rollout's steps) pass float64 arrays they made themselves. A singular matrix gives non-finite
entries instead of ``LinAlgError``: the callers check their results (``sct_drake.faults``).
"""

from __future__ import annotations

import numpy as np

try:
    from numpy.linalg import _umath_linalg

    def solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``np.linalg.solve(A, b)`` for a vector ``b``."""
        return _umath_linalg.solve1(A, b, signature="dd->d")

    def solve_matrix(A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """``np.linalg.solve(A, B)`` for a matrix ``B`` (every column solved)."""
        return _umath_linalg.solve(A, B, signature="dd->d")

    def inv(A: np.ndarray) -> np.ndarray:
        """``np.linalg.inv(A)``."""
        return _umath_linalg.inv(A, signature="d->d")

    def det(A: np.ndarray) -> float:
        """``np.linalg.det(A)``."""
        return float(_umath_linalg.det(A, signature="d->d"))
except (ImportError, AttributeError):  # pragma: no cover - another numpy layout
    solve = solve_matrix = np.linalg.solve
    inv = np.linalg.inv

    def det(A: np.ndarray) -> float:
        return float(np.linalg.det(A))
