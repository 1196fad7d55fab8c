"""LAPACK's solve, inverse, determinant and eigenvalues for small float matrices, without
numpy's wrappers.

``np.linalg.solve``, ``inv``, ``det`` and ``eigvals`` check their arguments, find a common type
and set an error state around the same gufuncs (``numpy.linalg._umath_linalg``) called here with the float
signature: the results are bit for bit the same, the Python around them a few microseconds
shorter. The loops that call them (the impedance law every control period, the IK's and the
rollout's steps) pass float64 arrays they made themselves. A singular matrix gives non-finite
entries instead of ``LinAlgError`` (and ``eigvals`` does not refuse a non-finite matrix): the
callers check their inputs and results (``sct_drake.control.faults``).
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

    def eigvals(A: np.ndarray) -> np.ndarray:
        """``np.linalg.eigvals(A)`` as complex numbers (numpy's drops a zero imaginary part; the
        real parts are the same)."""
        return _umath_linalg.eigvals(A, signature="d->D")
except (ImportError, AttributeError):  # pragma: no cover - another numpy layout
    solve = solve_matrix = np.linalg.solve
    inv, eigvals = np.linalg.inv, np.linalg.eigvals

    def det(A: np.ndarray) -> float:
        return float(np.linalg.det(A))
