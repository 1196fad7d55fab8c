"""sct_drake.geometry.lapack: numpy's results bit for bit, for the float matrices the loops pass."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from sct_drake.geometry import lapack

SIZES = st.integers(1, 9)
ENTRIES = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


def _well_posed(n: int, entries: np.ndarray) -> np.ndarray:
    """A matrix with a dominant diagonal (invertible) from the drawn entries."""
    A = entries.reshape(n, n)
    return A + np.diag(np.sum(np.abs(A), axis=1) + 1.0)


@settings(max_examples=60, deadline=None)
@given(data=st.data(), n=SIZES, columns=st.integers(1, 14))
def test_solve_inverse_and_determinant_are_numpys_bit_for_bit(data, n, columns):
    A = _well_posed(n, data.draw(arrays(np.float64, n * n, elements=ENTRIES)))
    b = data.draw(arrays(np.float64, n, elements=ENTRIES))
    B = data.draw(arrays(np.float64, (n, columns), elements=ENTRIES))
    assert np.array_equal(lapack.solve(A, b), np.linalg.solve(A, b))
    assert np.array_equal(lapack.solve_matrix(A, B), np.linalg.solve(A, B))
    assert np.array_equal(lapack.inv(A), np.linalg.inv(A))
    assert lapack.det(A) == float(np.linalg.det(A))


@settings(max_examples=60, deadline=None)
@given(data=st.data(), n=SIZES)
def test_eigenvalues_have_numpys_real_parts_on_strided_views(data, n):
    # A view with strides (as the law's slices of the mass matrix are) gives the same numbers.
    big = data.draw(arrays(np.float64, (n + 2, n + 2), elements=ENTRIES))
    A = big[1:-1, 1:-1]
    assert np.array_equal(lapack.eigvals(A).real, np.linalg.eigvals(A).real)
    assert np.array_equal(lapack.solve_matrix(_well_posed(n, big[:n, :n].copy()), A), np.linalg.solve(_well_posed(n, big[:n, :n].copy()), A))


def test_a_singular_matrix_gives_non_finite_entries_not_an_exception():
    with np.errstate(invalid="ignore"):
        assert not np.all(np.isfinite(lapack.solve(np.zeros((3, 3)), np.ones(3))))
