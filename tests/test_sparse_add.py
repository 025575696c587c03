"""solvers/sparse.csr_add: scipy's a + scale b, entry for entry and in scipy's order."""

import numpy as np
import scipy.sparse as sp

from snowmps.solvers.sparse import csr_add


def _unsorted(m, density, seed):
    """A random CSR matrix whose rows are shuffled (as assemble_viscous leaves them), with a
    few explicit zeros."""
    rng = np.random.default_rng(seed)
    a = sp.random(m, m, density=density, random_state=seed, format="csr")
    a.data[rng.random(a.nnz) < 0.05] = 0.0
    for i in range(m):
        lo, hi = a.indptr[i], a.indptr[i + 1]
        order = rng.permutation(hi - lo)
        a.indices[lo:hi] = a.indices[lo:hi][order]
        a.data[lo:hi] = a.data[lo:hi][order]
    a.has_sorted_indices = False
    return a


def _same(x, y):
    assert x.shape == y.shape
    np.testing.assert_array_equal(x.indptr, y.indptr)
    np.testing.assert_array_equal(x.indices, y.indices)
    np.testing.assert_array_equal(x.data, y.data)
    assert x.indices.dtype == y.indices.dtype and x.indptr.dtype == y.indptr.dtype


def test_unsorted_sum_has_scipys_entries_in_scipys_order():
    a, b = _unsorted(300, 0.05, 1), _unsorted(300, 0.08, 2)
    _same(csr_add(a, b, 0.37), a + 0.37 * b)
    # entries that cancel exactly are left out, as scipy leaves them out
    _same(csr_add(a, a, -1.0), a + (-1.0) * a)
    assert csr_add(a, a, -1.0).nnz == 0


def test_sorted_operands_are_merged_in_column_order():
    a = sp.random(200, 200, density=0.05, random_state=3, format="csr")
    d = sp.diags(np.linspace(-1.0, 1.0, 200)).tocsr()  # one zero on the diagonal
    out = csr_add(a, d)
    _same(out, a + d)
    assert out.has_sorted_indices
    # one sorted and one unsorted operand: scipy's unsorted order
    u = _unsorted(200, 0.05, 4)
    _same(csr_add(u, d, 2.0), u + 2.0 * d)
