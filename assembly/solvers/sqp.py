"""Sequential quadratic programming: hard constraints by Lagrange multipliers.

Minimize the soft energy ``E(x)`` subject to ``c_eq(x) = 0`` and ``c_in(x) >= 0``. Each
iteration takes a composite step (after Byrd and Omojokun). The normal step
(``normal_step``) is a Levenberg-Marquardt step toward the linearized constraints, so
that rows that are redundant, lose rank at the solution or cannot be met to first order
(a mate started exactly flipped) give a least-squares step instead of a singular or
inconsistent system. The tangential step then solves the quadratic program of the
Gauss-Newton model about it,

    min_t  g^T (d + t) + 1/2 (d + t)^T H (d + t)   subject to   A_eq t = 0,
           c_in + A_in (d + t) >= min(0, c_in + A_in d),

with ``H = 2 J^T J``, which ``t = 0`` satisfies: consistent however the rows depend on
each other. It is solved by a primal-dual active set over the inequalities
(``solve_qp``, which the spacetime module shares with its own Hessian), each change one
sparse KKT solve (``solve_kkt``). The step is taken by backtracking on the exact L1
merit function ``E + rho (|c_eq|_1 + |min(0, c_in)|_1)``. Bounds of the unknowns (free
parameters) join the inequalities.

``solve_kkt`` regularizes the KKT matrix to the quasi-definite
``[[H + E1, A^T], [A, -e2 I]]`` (``E1`` diagonal: each entry a small fraction of its
own curvature ``H_jj``, or where it has none of the largest, in the metric that the
caller gives: the SQP's is that of part sizes and radians) and refines the solution
against the unregularized system, so that redundant constraints (rank-deficient
``A``) and freedoms that no term touches (singular ``H``) give the minimum-norm step
instead of a singular matrix.
"""

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from assembly.core.state import Constraints
from assembly.solvers.banded import BandedLU, NotBanded, kkt_band_order, refined_solve
from assembly.solvers.base import Counted, Iterate, Stop
from assembly.solvers.newton import marquardt_scaling
from assembly.solvers.protocols import Options, State
from assembly.solvers.result import Termination
from energies.tolerances import (
    ACCELERATION_STEP,
    ARMIJO,
    DEPENDENT,
    INITIAL_DAMPING,
    KKT_REGULARIZATION,
    LEAST_DAMPING,
    MAX_ACCELERATION,
    MIN_DAMPING,
    NO_CURVATURE,
    PENALTY_MARGIN,
    QP_TOLERANCE,
    TINY,
)


@dataclass(frozen=True)
class KKTSolution:
    step: np.ndarray  # (n,)
    multipliers: np.ndarray  # (m,), for rows of A; c >= 0 rows are active when >= 0


def solve_kkt(
    hessian: sp.spmatrix,
    gradient: np.ndarray,
    jacobian: sp.spmatrix,
    values: np.ndarray,
    regularization: float = KKT_REGULARIZATION,
    refinements: int = 3,
    banded: bool = False,
    metric: float | np.ndarray = 1.0,
) -> KKTSolution:
    """The step and multipliers of ``min g^T d + d^T H d / 2`` s.t. ``values + jacobian d = 0``.

    Parameters
    ----------
    hessian : (n, n) sparse, symmetric positive semi-definite
    gradient : (n,), or (n, k) for k problems that share the matrices
    jacobian : (m, n) sparse
    values : (m,), or (m, k)
    regularization : relative size of the quasi-definite regularization; with 0 the
        exact KKT matrix (with the unknowns of a positive diagonal block of ``H``
        condensed, see ``_solve_condensed``) is factored with partial pivoting first,
        accurate however ill-conditioned, as for long spacetime problems; it is
        regularized only where it is singular.
    metric : (n,) or a number: the weights of the unknowns where ``H`` has no curvature,
        so that the step in the freedoms no term sees is the least in this metric.
    banded : the unknowns are in an order in which ``H`` is banded and each row of
        ``A`` touches a short run of them (a time order, say). Each multiplier is then
        placed among its row's columns and the KKT matrix is factored as a band
        (``BandedLU``), in time linear in ``n``.

    Returns
    -------
    KKTSolution, with multipliers ``mu`` such that ``g + H d = A^T mu``.
    """
    n, m = hessian.shape[0], jacobian.shape[0]
    hessian = sp.csr_matrix(hessian)
    jacobian = sp.csr_matrix(jacobian)
    gradient = np.asarray(gradient, dtype=float)
    values = np.asarray(values, dtype=float)
    if regularization == 0:
        try:
            return _solve_condensed(hessian, gradient, jacobian, values, banded)
        except (RuntimeError, np.linalg.LinAlgError):  # singular: redundant or free rows
            regularization = KKT_REGULARIZATION
    exact = sp.bmat([[hessian, jacobian.T], [jacobian, None]], format="csc")
    rhs = np.concatenate([-gradient, -values])
    h_scale = max(1.0, float(np.abs(hessian.diagonal()).max(initial=0.0)))
    row_norms = np.asarray(jacobian.multiply(jacobian).sum(axis=1)).ravel()
    a_scale = max(1.0, float(row_norms.max(initial=0.0)))
    diagonal = np.abs(hessian.diagonal())
    e1 = regularization * np.where(diagonal > NO_CURVATURE * h_scale, diagonal, h_scale * metric)
    e2 = regularization * a_scale
    regularized = sp.bmat(
        [[hessian + sp.diags(e1), jacobian.T], [jacobian, -e2 * sp.identity(m)]],
        format="csc",
    )
    factor = _factor(regularized, kkt_band_order(jacobian) if banded else None, symmetric=True)
    solution = factor.solve(rhs)
    for _ in range(refinements):
        solution = solution + factor.solve(rhs - exact @ solution)
    return KKTSolution(solution[:n], -solution[n:])


def _solve_condensed(hessian, gradient, jacobian, values, banded):
    """The exact KKT solve, with the unknowns of a positive diagonal ``H`` block condensed.

    An unknown ``j`` whose row of ``H`` is ``H_jj > 0`` alone (a force, in spacetime)
    is ``d_j = -(g_j + (A^T y)_j) / H_jj``. Eliminating them leaves
    ``[[H_rr, A_r^T], [A_r, -A_e D A_e^T]] (d_r, y) = (-g_r, -c + A_e D g_e)`` with
    ``D = diag(1 / H_jj)``: smaller, and narrower as a band. One step of iterative
    refinement follows where the normwise backward error is above round-off. Raises
    ``RuntimeError`` or ``np.linalg.LinAlgError`` when the matrix is singular.
    """
    n = hessian.shape[0]
    hessian = sp.csr_matrix(hessian, copy=True)
    hessian.eliminate_zeros()
    diagonal = hessian.diagonal()
    condensed = (np.diff(hessian.indptr) == 1) & (diagonal > 0)
    kept = np.flatnonzero(~condensed)
    a_kept, a_cond = jacobian[:, kept], jacobian[:, condensed]
    inverse = 1.0 / diagonal[condensed]
    coupling = a_cond @ sp.diags(inverse) @ a_cond.T
    matrix = sp.bmat([[hessian[kept][:, kept], a_kept.T], [a_kept, -coupling]], format="coo")
    inverse = inverse if gradient.ndim == 1 else inverse[:, None]
    g_cond = gradient[condensed]
    rhs = np.concatenate([-gradient[kept], -values + a_cond @ (g_cond * inverse)])
    if banded:
        try:
            factor = BandedLU(matrix, kkt_band_order(a_kept))
        except NotBanded as wide:
            raise np.linalg.LinAlgError(str(wide)) from wide
    else:
        factor = _factor(matrix, None, symmetric=False)
    largest = np.abs(matrix.data).max(initial=0.0)
    solution = refined_solve(factor, lambda x: matrix @ x, rhs, largest)
    y = solution[kept.size :]
    step = np.empty((n,) + gradient.shape[1:])
    step[kept] = solution[: kept.size]
    step[condensed] = -(g_cond + a_cond.T @ y) * inverse
    return KKTSolution(step, -y)


def _factor(matrix, order, symmetric):
    """A factorization with ``solve``: band LU in ``order`` where given, else SuperLU.

    A ``symmetric`` matrix (quasi-definite) is factored on its diagonal first, in a
    symmetric order; where round-off cancels a pivot to zero (a tiny regularization
    beside rows of order one), with partial pivoting instead.
    """
    if order is not None:
        try:
            return BandedLU(matrix, order)
        except NotBanded:
            pass
    matrix = sp.csc_matrix(matrix)
    if symmetric:
        try:
            return spla.splu(
                matrix,
                permc_spec="MMD_AT_PLUS_A",
                diag_pivot_thresh=0.0,
                options={"SymmetricMode": True},
            )
        except RuntimeError:  # a pivot lost to cancellation: partial pivoting is stable
            pass
    return spla.splu(matrix, permc_spec="COLAMD")


def solve_qp(
    hessian: sp.spmatrix,
    gradient: np.ndarray,
    constraints: Constraints,
    regularization: float = KKT_REGULARIZATION,
    max_changes: int = 100,
    tolerance: float = QP_TOLERANCE,
    metric: float | np.ndarray = 1.0,
    banded: bool = False,
    active: np.ndarray | None = None,
    blocks: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Active-set solution of the QP ``min g^T d + d^T H d / 2`` s.t. ``c_eq + A_eq d = 0``,
    ``c_in + A_in d >= 0``; returns ``(step, mu_eq, mu_in (q,), active rows)``.

    A primal-dual active set: each change solves the KKT system with the active
    inequalities as equalities (``solve_kkt``, with ``regularization``, ``metric`` and
    ``banded`` as there), then drops every active row whose multiplier is negative and
    adds every inactive one that the step would violate, all at once, so that
    thousands of contacts (a spacetime path along a floor) settle in a few changes.
    Where a set comes back (the all-at-once rule can cycle), one change at a time
    follows: the most violated row added, else the most negative multiplier dropped.
    ``tolerance`` is relative to the largest ``|c_in|`` (and multiplier), or 1.
    ``active``: rows to start from (a previous QP's), besides those violated now.

    ``blocks``: ``(block (q,), vector (q, w))``, where the inequality rows of one block
    touch only that block's ``w`` unknowns, with coefficients ``vector`` (a spacetime
    sample's position). The active rows of a block are then kept linearly independent
    (``independent_rows``), the active ones first, and a change adds only the most
    violated row of a block: the KKT matrix stays nonsingular however many obstacles
    meet at one sample, and nearly parallel rows (overlapping spheres) do not pin a
    sample to the far point where they cross. Where the only rows the step violates
    depend on active ones, the most violated takes the place of one of them
    (``_swapped``), or the QP stops at the step it has.
    """
    a_eq, a_in = constraints.equality_jacobian, constraints.inequality_jacobian
    c_eq, c_in = constraints.equality, constraints.inequality
    start = np.zeros(0, dtype=np.int64) if active is None else np.asarray(active)
    kept = independent_rows(start[start < c_in.size], blocks)
    active = _joined(kept, np.flatnonzero(c_in < 0), c_in, blocks)
    scale = tolerance * max(1.0, np.abs(c_in).max(initial=0.0))
    seen = set()
    for _ in range(max_changes):
        jacobian = sp.vstack([a_eq, a_in[active]], format="csr")
        values = np.concatenate([c_eq, c_in[active]])
        kkt = solve_kkt(
            hessian, gradient, jacobian, values, regularization, banded=banded, metric=metric
        )
        used, mu_active = active, kkt.multipliers[c_eq.size :]
        predicted = c_in + a_in @ kkt.step
        predicted[active] = np.inf
        violated = np.flatnonzero(predicted < -scale)
        negative = mu_active < -tolerance * max(1.0, np.abs(mu_active).max(initial=0.0))
        if not violated.size and not negative.any():
            break
        active = _joined(used[~negative], violated, predicted, blocks)
        if np.array_equal(active, used) and violated.size:  # each depends on active rows
            active = _swapped(used, mu_active, violated, predicted, blocks)
            if active is None:
                break
        if active.tobytes() in seen:
            added = np.setdiff1d(_joined(used, violated, predicted, blocks), used)
            if added.size:
                active = np.union1d(used, added[np.argmin(predicted[added])])
            elif negative.any():
                active = np.delete(used, np.argmin(mu_active))
            else:
                break
        if np.array_equal(active, used):
            break
        seen.add(active.tobytes())
    mu_in = np.zeros(c_in.size)
    mu_in[used] = mu_active
    return kkt.step, kkt.multipliers[: c_eq.size], mu_in, used


def _joined(kept, violated, values, blocks):
    """The sorted active set of the ``kept`` rows and the ``violated`` ones (by ``values``,
    lowest first) that join them: every one without ``blocks``; with ``blocks``, of
    those independent of the kept rows and of each other, the most violated one a block."""
    violated = np.setdiff1d(violated, kept)
    violated = violated[np.argsort(values[violated], kind="stable")]
    if blocks is None:
        return np.union1d(kept, violated).astype(np.int64)
    fresh = violated[np.isin(violated, independent_rows(np.concatenate([kept, violated]), blocks))]
    fresh = fresh[np.sort(np.unique(blocks[0][fresh], return_index=True)[1])]
    return np.union1d(kept, fresh).astype(np.int64)


def _swapped(used, mu_used, violated, values, blocks):
    """The active set with the most violated row in place of an active row of its block,
    where every violated row depends on active ones: the row that the dual step of
    Goldfarb and Idnani drops. With ``v = sum_j alpha_j a_j`` over the block's active
    rows, it is the one of least ``mu_j / alpha_j`` among ``alpha_j > 0``; ``None``
    where there is none (the rows contradict each other, or the row depends on rows
    outside its block)."""
    block, vector = blocks
    row = violated[np.argmin(values[violated])]
    mine = np.flatnonzero(block[used] == block[row])
    if not mine.size:
        return None
    alpha = np.linalg.lstsq(vector[used[mine]].T, vector[row], rcond=None)[0]
    positive = alpha > DEPENDENT * np.abs(alpha).max()
    if not positive.any():
        return None
    ratio = np.where(positive, mu_used[mine] / np.where(positive, alpha, 1.0), np.inf)
    return np.union1d(np.delete(used, mine[np.argmin(ratio)]), [row]).astype(np.int64)


def independent_rows(
    rows: npt.ArrayLike, blocks: tuple[np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """The sorted rows of ``rows`` (in order of preference) that are independent in blocks.

    ``blocks`` is ``(block (q,), vector (q, w))`` as in ``solve_qp``; a row is kept where
    its vector has more than ``DEPENDENT`` of its length outside the span of the kept
    rows of its block that come before it, and its block has fewer than ``w`` kept rows.
    Without ``blocks``, every row is kept. Gram-Schmidt in rounds: round ``r`` takes
    the ``r``-th row of every block at once.
    """
    rows = np.asarray(rows, dtype=np.int64)
    if blocks is None or rows.size == 0:
        return np.unique(rows)
    rows = rows[np.sort(np.unique(rows, return_index=True)[1])]
    block, vector = blocks
    order = np.argsort(block[rows], kind="stable")
    rows = rows[order]
    ids = block[rows]
    first = np.r_[True, ids[1:] != ids[:-1]]
    group = np.cumsum(first) - 1
    rank = np.arange(rows.size) - np.flatnonzero(first)[group]
    vectors = vector[rows]
    lengths = np.linalg.norm(vectors, axis=1)
    width = vector.shape[1]
    basis = np.zeros((group[-1] + 1, width, width))
    count = np.zeros(group[-1] + 1, dtype=np.int64)
    keep = np.zeros(rows.size, dtype=bool)
    by_rank = np.argsort(rank, kind="stable")
    bounds = np.searchsorted(rank[by_rank], np.arange(rank.max() + 2))
    for r in range(rank.max() + 1):
        at = by_rank[bounds[r] : bounds[r + 1]]
        at = at[count[group[at]] < width]
        if not at.size:
            continue
        g = group[at]
        outside = vectors[at] - np.einsum(
            "bij,bi->bj", basis[g], np.einsum("bij,bj->bi", basis[g], vectors[at])
        )
        size = np.linalg.norm(outside, axis=1)
        fresh = size > DEPENDENT * lengths[at]
        at, g = at[fresh], g[fresh]
        basis[g, count[g]] = outside[fresh] / size[fresh, None]
        count[g] += 1
        keep[at] = True
    return np.sort(rows[keep])


def _constraints_of(problem, iterate):
    """The hard constraints at an iterate, with the bounds of its unknowns where it has any."""
    constraints = iterate.memory.get("constraints") or Constraints.none(problem.size)
    return _with_bounds(problem, iterate.state, constraints)


def _values_at(problem, state):
    """The hard constraints' and bounds' values at a state, without Jacobians."""
    return _with_bounds(problem, state, problem.constraints(state, jacobian=False))


def _with_bounds(problem, state, constraints):
    """``constraints`` with the bounds of the unknowns after their inequalities."""
    if not hasattr(problem, "bound_constraints") or not problem.parameter_free.any():
        return constraints
    bounds = problem.bound_constraints(state)
    if not bounds.inequality.size:
        return constraints
    jacobian = constraints.inequality_jacobian
    if jacobian is not None:
        jacobian = sp.vstack([jacobian, bounds.inequality_jacobian], format="csr")
    return Constraints(
        constraints.equality,
        constraints.equality_jacobian,
        np.concatenate([constraints.inequality, bounds.inequality]),
        jacobian,
    )


def l1_violation(constraints: Constraints) -> float:
    """``sum |c_eq| + sum max(0, -c_in)``: the violation in the L1 merit function."""
    return float(
        np.abs(constraints.equality).sum() + np.maximum(0.0, -constraints.inequality).sum()
    )


class SQP:
    """The SQP method of the module, damped as ``newton`` is.

    The model Hessian is ``2 (J^T J + lambda D)``, with ``newton``'s Marquardt scaling
    ``D`` and damping ``lambda = mu |r| / |r_0|``; ``mu`` falls by 4 where the merit
    function falls by more than three quarters of what the model predicts (never below
    ``min_damping``) and grows by 4 where it falls by less than a quarter or the step was
    shortened, so that long chains of soft terms take damped Gauss-Newton steps instead
    of overshooting. The normal step is damped by ``mu |c|_1 / |c_0|_1`` alike, ``c_0``
    the first violation it met.
    """

    name = "sqp"
    takes_hard = True
    options: Options = {
        "regularization": KKT_REGULARIZATION,
        "max_backtracks": 40,
        "damping": INITIAL_DAMPING,
        "min_damping": MIN_DAMPING,
    }

    def init_state(self, problem: Counted, state: State, options: Options) -> Iterate:
        iterate = problem.iterate(state)
        iterate.memory.update(
            penalty=0.0,
            damping=options["damping"],
            start_norm=max(np.sqrt(iterate.energy), TINY),
        )
        return iterate

    def update(self, problem: Counted, iterate: Iterate, options: Options) -> Iterate:
        constraints = _constraints_of(problem, iterate)
        soft_gradient = 2.0 * (iterate.jacobian.T @ iterate.residual)
        normal = (iterate.jacobian.T @ iterate.jacobian).tocsr()
        mu = iterate.memory["damping"]
        lam = mu * np.sqrt(iterate.energy) / iterate.memory["start_norm"]
        hessian = 2.0 * (normal + sp.diags(lam * marquardt_scaling(problem, normal)))
        violation = l1_violation(constraints)
        start_violation = iterate.memory.get("start_violation") or violation
        toward = normal_step(
            problem, iterate, constraints, mu * violation / max(start_violation, TINY)
        )
        step, mu_eq, mu_in, _ = solve_qp(
            hessian,
            soft_gradient + hessian @ toward,
            _tangential(constraints, toward),
            options["regularization"],
            metric=problem.variable_scale() ** -2.0,
        )
        step = step + toward
        largest = max(np.abs(mu_eq).max(initial=0.0), np.abs(mu_in).max(initial=0.0))
        penalty = max(iterate.memory["penalty"], 2.0 * largest + PENALTY_MARGIN)
        merit = iterate.energy + penalty * violation
        reduction = violation - l1_violation(_linearized(constraints, step))
        slope = min(float(soft_gradient @ step) - penalty * reduction, 0.0)

        def merit_at(delta):
            state = problem.retract(iterate.state, delta)
            trial = problem.constraints(state, jacobian=False) if problem.has_hard else None
            value = problem.energy(state) + (penalty * l1_violation(trial) if trial else 0.0)
            return state, value

        state, new_merit = merit_at(step)
        alpha, accepted = 1.0, new_merit <= merit + ARMIJO * slope and np.isfinite(new_merit)
        for _ in range(options["max_backtracks"]):
            if accepted:
                break
            alpha *= 0.5
            state, new_merit = merit_at(alpha * step)
            accepted = new_merit <= merit + ARMIJO * alpha * slope and np.isfinite(new_merit)
        else:
            raise Stop(Termination.SMALL_STEP, "the merit function found no decrease")
        predicted = (
            -float(soft_gradient @ step + 0.5 * step @ (hessian @ step)) + penalty * reduction
        )
        gain = (merit - new_merit) / predicted if predicted > 0 else 0.0
        if alpha < 1.0 or gain < 0.25:
            mu *= 4.0
        elif gain > 0.75:
            mu = max(mu / 4.0, options["min_damping"])
        candidate = problem.iterate(state, counted=True)
        new_constraints = _constraints_of(problem, candidate)
        new_soft_gradient = 2.0 * (candidate.jacobian.T @ candidate.residual)
        candidate.gradient = new_soft_gradient - (
            new_constraints.equality_jacobian.T @ mu_eq
            + new_constraints.inequality_jacobian.T @ mu_in
        )
        candidate.step = float(np.linalg.norm(alpha * step / problem.variable_scale()))
        candidate.memory.update(
            penalty=penalty,
            multipliers=(mu_eq, mu_in),
            damping=mu,
            start_norm=iterate.memory["start_norm"],
            start_violation=start_violation,
        )
        return candidate


def normal_step(
    problem: Counted, iterate: Iterate, constraints: Constraints, damping: float
) -> np.ndarray:
    """``(n,)`` the damped Gauss-Newton step toward the hard constraints, with its
    geodesic acceleration where that leaves less violation.

    The least ``|c + A d|^2 + damping d^T D d`` over the equalities and the violated
    inequalities, with ``newton``'s Marquardt scaling ``D`` of ``A^T A`` and ``damping``
    relative to ``D``, shrinking with the violation: a Levenberg-Marquardt step, zero
    rather than a singular solve where the rows' linearization cannot reduce the
    violation (a mate started exactly flipped), and the least-squares step where rows
    are redundant (a mate's axis rows: three for two freedoms). Solved as the
    quasi-definite system ``[[damping D, A^T], [A, -I]] (d, y) = (0, -c)``. Where the
    solution is singular (freedoms the rows hold only to second order, as in a planar
    loop of mates without twist) such a step halves the distance each time; the
    acceleration ``a / 2`` from ``c''`` along ``d`` (as ``newton``'s) shortens that.
    """
    violated = constraints.inequality < 0
    values = np.concatenate([constraints.equality, constraints.inequality[violated]])
    if not values.any():
        return np.zeros(problem.size)
    rows = sp.vstack(
        [constraints.equality_jacobian, constraints.inequality_jacobian[violated]], format="csr"
    )
    scaling = marquardt_scaling(problem, (rows.T @ rows).tocsr())
    lam = max(damping, LEAST_DAMPING)
    system = sp.bmat(
        [[sp.diags(lam * scaling), rows.T], [rows, -sp.identity(values.size)]], format="csc"
    )
    factor = _factor(system, None, symmetric=True)
    padding = np.zeros(problem.size)

    def solve(rhs):
        return factor.solve(np.concatenate([padding, -rhs]))[: problem.size]

    step = solve(values)
    h = ACCELERATION_STEP
    ahead = _violated_rows(_values_at(problem, problem.retract(iterate.state, h * step)), violated)
    second = (2.0 / h) * ((ahead - values) / h - rows @ step)
    acceleration = 0.5 * solve(second)
    size = float(np.linalg.norm(step / problem.variable_scale()))
    if not np.all(np.isfinite(acceleration)) or not size:
        return step
    if np.linalg.norm(acceleration / problem.variable_scale()) > MAX_ACCELERATION * size:
        return step
    plain = _values_at(problem, problem.retract(iterate.state, step))
    faster = _values_at(problem, problem.retract(iterate.state, step + acceleration))
    return step + acceleration if l1_violation(faster) < l1_violation(plain) else step


def _violated_rows(constraints, violated):
    """The equalities' values and those of the inequalities ``violated`` marks."""
    return np.concatenate([constraints.equality, constraints.inequality[violated]])


def _tangential(constraints, toward):
    """The QP's constraints on a step ``t`` taken after the normal step ``toward``: the
    equalities' linearization kept where ``toward`` left it (``A_eq t = 0``), and each
    inequality kept satisfied, or no more violated than ``toward`` left it."""
    after = constraints.inequality + constraints.inequality_jacobian @ toward
    return Constraints(
        np.zeros(constraints.equality.size),
        constraints.equality_jacobian,
        np.maximum(after, 0.0),
        constraints.inequality_jacobian,
    )


def _linearized(constraints, step):
    """The constraints' linearization ``c + A d`` at a step, as ``Constraints``."""
    return Constraints(
        constraints.equality + constraints.equality_jacobian @ step,
        None,
        constraints.inequality + constraints.inequality_jacobian @ step,
        None,
    )
