"""Sequential quadratic programming: hard constraints by Lagrange multipliers.

Minimize the soft energy ``E(x)`` subject to ``c_eq(x) = 0`` and ``c_in(x) >= 0``. Each
iteration solves the quadratic program of the Gauss-Newton model,

    min_d  g^T d + 1/2 d^T H d   subject to   c_eq + A_eq d = 0,  c_in + A_in d >= 0,

with ``H = 2 J^T J``, by a primal active set over the inequalities, each step one sparse
KKT solve (``solve_kkt``, which the spacetime module calls with its own Hessian). The
step is taken by backtracking on the exact L1 merit function
``E + rho (|c_eq|_1 + |min(0, c_in)|_1)``.

``solve_kkt`` regularizes the KKT matrix to the quasi-definite
``[[H + e1 I, A^T], [A, -e2 I]]`` and refines the solution against the unregularized
system, so that redundant constraints (rank-deficient ``A``) and freedoms that no term
touches (singular ``H``) give the minimum-norm step instead of a singular matrix.
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from assembly.problem import Constraints
from assembly.solvers.banded import BandedLU, NotBanded, refined_solve
from assembly.solvers.base import Stop
from assembly.solvers.result import Termination


@dataclass(frozen=True)
class KKTSolution:
    step: np.ndarray  # (n,)
    multipliers: np.ndarray  # (m,), for rows of A; c >= 0 rows are active when >= 0


def solve_kkt(
    hessian, gradient, jacobian, values, regularization=1e-10, refinements=3, banded=False
):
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
            regularization = 1e-10
    exact = sp.bmat([[hessian, jacobian.T], [jacobian, None]], format="csc")
    rhs = np.concatenate([-gradient, -values])
    h_scale = max(1.0, float(np.abs(hessian.diagonal()).max(initial=0.0)))
    row_norms = np.asarray(jacobian.multiply(jacobian).sum(axis=1)).ravel()
    a_scale = max(1.0, float(row_norms.max(initial=0.0)))
    e1, e2 = regularization * h_scale, regularization * a_scale
    regularized = sp.bmat(
        [[hessian + e1 * sp.identity(n), jacobian.T], [jacobian, -e2 * sp.identity(m)]],
        format="csc",
    )
    factor = _factor(regularized, _band_order(jacobian) if banded else None, symmetric=True)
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
    factor = _factor(matrix, _band_order(a_kept) if banded else None, symmetric=False)
    largest = np.abs(matrix.data).max(initial=0.0)
    solution = refined_solve(factor, lambda x: matrix @ x, rhs, largest)
    y = solution[kept.size :]
    step = np.empty((n,) + gradient.shape[1:])
    step[kept] = solution[: kept.size]
    step[condensed] = -(g_cond + a_cond.T @ y) * inverse
    return KKTSolution(step, -y)


def _band_order(jacobian):
    """Order of the KKT unknowns ``(d, mu)`` with each row's multiplier amid its columns.

    A multiplier goes after the unknown at the middle of its row's columns.
    """
    n, m = jacobian.shape[1], jacobian.shape[0]
    jacobian = sp.csr_matrix(jacobian)
    counts = np.diff(jacobian.indptr)
    starts = np.minimum(jacobian.indptr[:-1], max(jacobian.nnz - 1, 0))
    middle = np.full(m, float(n))  # empty rows go last
    if jacobian.nnz:
        low = np.minimum.reduceat(jacobian.indices, starts)
        high = np.maximum.reduceat(jacobian.indices, starts)
        middle = np.where(counts > 0, (low + high) / 2.0, middle)
    return np.argsort(np.concatenate([np.arange(n, dtype=float), middle]), kind="stable")


def _factor(matrix, order, symmetric):
    """A factorization with ``solve``: band LU in ``order`` where given, else SuperLU."""
    if order is not None:
        try:
            return BandedLU(matrix, order)
        except NotBanded:
            pass
    matrix = sp.csc_matrix(matrix)
    if symmetric:
        return spla.splu(
            matrix,
            permc_spec="MMD_AT_PLUS_A",
            diag_pivot_thresh=0.0,
            options={"SymmetricMode": True},
        )
    return spla.splu(matrix, permc_spec="COLAMD")


def solve_qp(
    hessian, gradient, constraints, regularization=1e-10, max_iterations=100, tolerance=1e-12
):
    """Active-set solution of the SQP subproblem; returns ``(step, mu_eq, mu_in)``."""
    a_eq, a_in = constraints.equality_jacobian, constraints.inequality_jacobian
    c_eq, c_in = constraints.equality, constraints.inequality
    active = np.flatnonzero(c_in <= tolerance)
    for _ in range(max_iterations):
        jacobian = sp.vstack([a_eq, a_in[active]], format="csr")
        values = np.concatenate([c_eq, c_in[active]])
        kkt = solve_kkt(hessian, gradient, jacobian, values, regularization)
        mu_active = kkt.multipliers[c_eq.size :]
        predicted = c_in + a_in @ kkt.step
        inactive = np.setdiff1d(np.arange(c_in.size), active)
        violated = inactive[predicted[inactive] < -tolerance]
        if violated.size:
            active = np.union1d(active, violated[np.argmin(predicted[violated])])
            continue
        if mu_active.size and mu_active.min() < -tolerance:
            active = np.delete(active, np.argmin(mu_active))
            continue
        break
    mu_in = np.zeros(c_in.size)
    mu_in[active] = kkt.multipliers[c_eq.size :]
    return kkt.step, kkt.multipliers[: c_eq.size], mu_in


def _constraints_of(problem, iterate):
    return iterate.memory.get("constraints") or Constraints.none(problem.size)


def l1_violation(constraints):
    return float(
        np.abs(constraints.equality).sum() + np.maximum(0.0, -constraints.inequality).sum()
    )


class SQP:
    name = "sqp"
    takes_hard = True
    options = {"regularization": 1e-10, "max_backtracks": 40}

    def init_state(self, problem, state, options):
        iterate = problem.iterate(state)
        iterate.memory.update(penalty=0.0)
        return iterate

    def update(self, problem, iterate, options):
        constraints = _constraints_of(problem, iterate)
        soft_gradient = 2.0 * (iterate.jacobian.T @ iterate.residual)
        hessian = 2.0 * (iterate.jacobian.T @ iterate.jacobian)
        step, mu_eq, mu_in = solve_qp(
            hessian, soft_gradient, constraints, options["regularization"]
        )
        largest = max(np.abs(mu_eq).max(initial=0.0), np.abs(mu_in).max(initial=0.0))
        penalty = max(iterate.memory["penalty"], 2.0 * largest + 1e-12)
        violation = l1_violation(constraints)
        merit = iterate.energy + penalty * violation
        slope = float(soft_gradient @ step) - penalty * violation
        alpha = 1.0
        for _ in range(options["max_backtracks"]):
            state = problem.retract(iterate.state, alpha * step)
            trial = problem.constraints(state, jacobian=False) if problem.has_hard else None
            new_merit = problem.energy(state) + (penalty * l1_violation(trial) if trial else 0.0)
            if new_merit <= merit + 1e-4 * alpha * min(slope, 0.0) and np.isfinite(new_merit):
                break
            alpha *= 0.5
        else:
            raise Stop(Termination.SMALL_STEP, "the merit function found no decrease")
        candidate = problem.iterate(state, counted=True)
        new_constraints = _constraints_of(problem, candidate)
        new_soft_gradient = 2.0 * (candidate.jacobian.T @ candidate.residual)
        candidate.gradient = new_soft_gradient - (
            new_constraints.equality_jacobian.T @ mu_eq
            + new_constraints.inequality_jacobian.T @ mu_in
        )
        candidate.step = float(np.linalg.norm(alpha * step / problem.variable_scale()))
        candidate.memory.update(penalty=penalty, multipliers=(mu_eq, mu_in))
        return candidate
