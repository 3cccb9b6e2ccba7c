import numpy as np
import pytest
import scipy.sparse as sp

from assembly.solvers.banded import MAX_BANDWIDTH, BandedLU, BandPattern, NotBanded
from assembly.solvers.sqp import independent_rows, solve_kkt


def banded_matrix(size, width, seed):
    rng = np.random.default_rng(seed)
    offsets = range(-width, width + 1)
    diagonals = [rng.normal(size=size - abs(k)) for k in offsets]
    return sp.diags(diagonals, list(offsets), format="csr")


def test_band_lu_solves_a_banded_matrix_given_in_shuffled_order():
    size = 400
    banded = banded_matrix(size, 3, seed=0)
    order = np.random.default_rng(1).permutation(size)
    # matrix[order[k], order[l]] = banded[k, l]
    shuffle = sp.csr_matrix((np.ones(size), (order, np.arange(size))), shape=(size, size))
    matrix = shuffle @ banded @ shuffle.T
    rhs = np.random.default_rng(2).normal(size=(size, 2))
    factor = BandedLU(matrix, order)
    assert (factor.lower, factor.upper) == (3, 3)
    np.testing.assert_allclose(factor.solve(rhs), np.linalg.solve(matrix.toarray(), rhs), rtol=1e-9)
    np.testing.assert_allclose(
        factor.solve(rhs[:, 0]), np.linalg.solve(matrix.toarray(), rhs[:, 0]), rtol=1e-9
    )


def test_a_band_pattern_found_once_factors_each_matrix_of_its_pattern():
    size = 300
    order = np.random.default_rng(3).permutation(size)
    shuffle = sp.csr_matrix((np.ones(size), (order, np.arange(size))), shape=(size, size))
    pattern_of = sp.coo_matrix(shuffle @ banded_matrix(size, 4, seed=0) @ shuffle.T)
    rows, cols = pattern_of.row, pattern_of.col
    pattern = BandPattern(size, order, np.r_[rows, rows[:50]], np.r_[cols, cols[:50]])
    rhs = np.random.default_rng(4).normal(size=size)
    for seed in (5, 6):
        values = np.random.default_rng(seed).normal(size=rows.size + 50)
        # the repeated entries add up, as in a sum of terms
        matrix = sp.coo_matrix((values, (np.r_[rows, rows[:50]],
                                          np.r_[cols, cols[:50]])), shape=(size, size))  # fmt: skip
        factor = BandedLU.from_pattern(pattern, values)
        np.testing.assert_allclose(
            factor.solve(rhs), np.linalg.solve(matrix.toarray(), rhs), rtol=1e-8
        )
    with pytest.raises(NotBanded):
        BandPattern(size, np.arange(size), np.array([0]), np.array([MAX_BANDWIDTH + 1]))


def test_band_lu_refuses_wide_and_singular_matrices():
    with pytest.raises(NotBanded):
        BandedLU(banded_matrix(300, MAX_BANDWIDTH + 1, seed=0), np.arange(300))
    singular = sp.diags([np.r_[1.0, 0.0, 1.0]], [0])
    with pytest.raises(np.linalg.LinAlgError):
        BandedLU(singular, np.arange(3))


def time_ordered_qp(n, seed):
    """A QP shaped like spacetime's: unknowns ``x_0, x_1, f_1, x_2, f_2, ...``.

    Second differences of ``x`` minus ``f`` as equality rows, two end conditions,
    a diagonal Hessian on the ``f``, and a small dense block coupling ``x_0`` and ``x_1``
    so that not every weighted unknown can be condensed.
    """
    rng = np.random.default_rng(seed)
    x = np.r_[0, 1 + 2 * np.arange(n - 1)]
    f = 2 + 2 * np.arange(n - 2)
    size = n + n - 2
    rows, cols, data = [], [], []
    for i in range(1, n - 1):
        for column, value in ((x[i - 1], 1.0), (x[i], -2.0), (x[i + 1], 1.0), (f[i - 1], -1.0)):
            rows.append(i - 1)
            cols.append(column)
            data.append(value)
    rows += [n - 2, n - 1, n - 1]
    cols += [x[0], x[-1], x[-2]]
    data += [1.0, 1.0, -1.0]
    jacobian = sp.csr_matrix((data, (rows, cols)), shape=(n, size))
    diagonal = np.zeros(size)
    diagonal[f] = rng.uniform(1.0, 3.0, size=f.size)
    coupling = sp.csr_matrix(
        ([1.0, 0.5, 0.5, 1.0], ([0, 0, 1, 1], [0, 1, 0, 1])), shape=(size,) * 2
    )
    hessian = sp.diags(diagonal) + coupling
    gradient = rng.normal(size=(size, 3))
    values = rng.normal(size=(n, 3))
    return hessian, gradient, jacobian, values


def dense_kkt(hessian, gradient, jacobian, values):
    n = hessian.shape[0]
    matrix = np.block(
        [
            [hessian.toarray(), jacobian.T.toarray()],
            [jacobian.toarray(), np.zeros((jacobian.shape[0],) * 2)],
        ]
    )
    solution = np.linalg.solve(matrix, -np.concatenate([gradient, values]))
    return solution[:n], -solution[n:]


@pytest.mark.parametrize("banded", [False, True])
def test_the_condensed_kkt_solve_equals_the_dense_one(banded):
    hessian, gradient, jacobian, values = time_ordered_qp(60, seed=4)
    step, multipliers = dense_kkt(hessian, gradient, jacobian, values)
    for column in (slice(None), 0):
        kkt = solve_kkt(
            hessian,
            gradient[:, column],
            jacobian,
            values[:, column],
            regularization=0,
            banded=banded,
        )
        scale = np.abs(step).max()
        np.testing.assert_allclose(kkt.step, step[:, column], atol=1e-10 * scale)
        np.testing.assert_allclose(
            kkt.multipliers, multipliers[:, column], atol=1e-10 * np.abs(multipliers).max()
        )


def test_redundant_rows_fall_back_to_the_minimum_norm_step():
    hessian, gradient, jacobian, values = time_ordered_qp(30, seed=5)
    doubled = sp.vstack([jacobian, jacobian[-1]], format="csr")
    kkt = solve_kkt(
        hessian,
        gradient[:, 0],
        doubled,
        np.r_[values[:, 0], values[-1, 0]],
        regularization=0,
        banded=True,
    )
    step, _ = dense_kkt(hessian, gradient[:, 0], jacobian, values[:, 0])
    np.testing.assert_allclose(kkt.step, step, atol=1e-6 * np.abs(step).max())


def test_band_lu_from_entry_families_equals_the_one_from_the_matrix():
    size = 200
    banded = banded_matrix(size, 2, seed=6).tocoo()
    split = banded.row <= banded.col  # two families that overlap on the diagonal
    diagonal = np.arange(size)
    entries = [
        (banded.row[split], banded.col[split], banded.data[split]),
        (banded.row[~split], banded.col[~split], banded.data[~split]),
        (diagonal, diagonal, np.full(size, 5.0)),
    ]
    matrix = banded + 5.0 * sp.identity(size)
    order = np.arange(size)
    rhs = np.random.default_rng(7).normal(size=size)
    np.testing.assert_allclose(
        BandedLU.from_entries(size, order, entries).solve(rhs),
        BandedLU(matrix, order).solve(rhs),
        rtol=1e-12,
    )


def test_independent_rows_keep_a_basis_of_each_block_in_order_of_preference():
    e1, e2, e3 = np.eye(3)
    vectors = np.array([e1, e1, e1 + 1e-9 * e2, e1 + e2, e2, e3, e1 + e3, -e1, e3, 2 * e3])
    blocks = np.array([0, 0, 0, 0, 0, 0, 0, 1, 1, 1])
    # block 0: a copy of e1, a near-copy and e1 + e2 (in the span of e1 and e2) are dropped,
    # and e1 + e3 once three rows are kept; block 1: e3 again, scaled
    kept = independent_rows([0, 1, 2, 4, 3, 5, 6, 7, 8, 9], (blocks, vectors))
    np.testing.assert_array_equal(kept, [0, 4, 5, 7, 8])
    # the order decides which of the dependent rows stays
    np.testing.assert_array_equal(independent_rows([9, 8, 7], (blocks, vectors)), [7, 9])
    assert independent_rows([3, 1], None).tolist() == [1, 3]
    zero = (np.array([0]), np.zeros((1, 3)))
    assert independent_rows([0], zero).size == 0


def test_a_violated_row_that_depends_on_an_active_one_takes_its_place():
    from assembly.core.state import Constraints
    from assembly.solvers.sqp import solve_qp

    # min |d|^2 / 2 subject to d_z >= 1 (row 0, active at the start), d_z >= 2 (row 1,
    # the most violated, parallel to row 0) and d_x >= 1 (row 2), all on one block
    vectors = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    constraints = Constraints(
        np.zeros(0), sp.csr_matrix((0, 3)), np.array([-1.0, -2.0, -1.0]), sp.csr_matrix(vectors)
    )
    step, _, multipliers, active = solve_qp(
        sp.identity(3, format="csr"),
        np.zeros(3),
        constraints,
        active=np.array([0]),
        blocks=(np.zeros(3, dtype=np.int64), vectors),
    )
    np.testing.assert_allclose(step, [1.0, 0.0, 2.0], atol=1e-8)
    assert active.tolist() == [1, 2] and multipliers[0] == 0.0
