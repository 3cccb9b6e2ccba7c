"""A primal-dual interior point for a particle's spacetime problem with inequalities.

The problem of ``assembly.dynamics.particle``: minimize ``F = sum |phi_i|^2`` over the
time-ordered unknowns ``v = (x, phi)``, subject to the linear equalities ``A v = b``
(dynamics, positions, velocities) and the inequalities ``c(x) >= 0`` (planes, spheres,
meshes), each on one sample's position. With slacks ``s > 0`` and multipliers ``z > 0``
of the inequalities, each iteration takes a Newton step on the barrier problem's
conditions

    grad F - A^T y - J^T z = 0,   A v = b,   c(x) - s = 0,   s z = mu,

with the Hessian of ``F`` (``2 I`` on the forces; the constraints' curvature is left
out, as the SQP leaves it out, and a second-order correction makes up for it where the
line search needs it). The slacks and their multipliers are eliminated, which adds
``J^T diag(z / s) J`` to the Hessian: a 3 x 3 block per sample, since each row of ``J``
touches one sample. The forces are condensed as in ``sqp.solve_kkt``. What is left
keeps one sparsity pattern for the whole solve, banded in time order
(``ObstacleSystem``), so each iteration costs a ``bincount``, one LAPACK band LU and a
few band solves, in time linear in ``n``. The number of iterations does not grow with
``n``, where an active set's does: the floor is weakly active at thousands of samples,
with multipliers of round-off, and each QP of an active-set SQP changed a few of them.
"""

import time
from dataclasses import dataclass

import numpy as np

from assembly.core.status import past
from assembly.dynamics.axis_system import DIM
from assembly.dynamics.obstacle_system import ObstacleSystem
from assembly.dynamics.particle import (
    Layout,
    Particle,
    inequality_curvature,
    inequality_rows,
    linear_constraints,
    size_of,
)
from energies.tolerances import (
    ARMIJO,
    BOUNDARY_FRACTION,
    CURVATURE_SHARE,
    DYNAMICS_VIOLATION,
    FEASIBLE_VIOLATION,
    FILTER_SHARE,
    INTERIOR_CENTRALITY,
    INTERIOR_GAP,
    INTERIOR_STATIONARITY,
    PENALTY_SHARE,
)

BARRIER_START = 10.0
"""The barrier starts at this many times the start's objective over the
inequalities' count: far enough from the obstacles that a path through a forest of
spheres is not held at each one's boundary (1e-2 took 100 iterations and more where
10 takes 40), and no slower from a start near the optimum."""

BARRIER_ACCURACY = 10.0
"""The barrier falls once its barrier problem is solved to this many
times the barrier: stationarity, feasibility and each ``s_i z_i - mu``, in units of
the objective."""

CENTRALITY_SPREAD = 1e10
"""After each step, the complementarity products ``s_i z_i`` are kept
within this factor of their mean (the multipliers are clipped): no slack reaches zero
ahead of the barrier, which keeps ``z / s`` and the Newton matrix's conditioning
bounded."""

INFEASIBILITY_GROWTH = 1e4
"""A step that the line search's filter takes keeps the infeasibility within this many
times the first iterate's (or the obstacles' size)."""

MAX_BACKTRACKS = 30
"""The line search halves the primal step at most this many times in its line
search; after that, the last step is taken."""


@dataclass
class InteriorResult:
    """Where the interior point stopped: positions ``x (n, 3)`` and scaled forces
    ``phi (n, 3)`` (zero at both ends), and whether the stopping rule held."""

    x: np.ndarray
    phi: np.ndarray
    iterations: int
    converged: bool
    time_limited: bool
    history: list[np.ndarray]  # x (n, 3) of every iterate
    setup_seconds: float  # building the Newton matrix's pattern


@dataclass
class _Point:
    """An iterate: positions ``x (n, 3)``, interior scaled forces ``phi (n - 2, 3)``,
    slacks ``s (q,)`` and multipliers ``z (q,)`` of the inequalities, multipliers ``y``
    of the equalities, and the inequalities at ``x``: values ``c (q,)``, their samples
    ``(q,)``, position gradients ``(q, 3)`` and rows ``(q,)``."""

    x: np.ndarray
    phi: np.ndarray
    s: np.ndarray
    z: np.ndarray
    y: np.ndarray
    c: np.ndarray
    samples: np.ndarray
    gradients: np.ndarray
    rows: np.ndarray  # of each inequality among those ``inequality_rows`` gives


@dataclass
class _Step:
    """A Newton step of ``_Point``'s unknowns; ``y`` is the equalities' new multiplier."""

    x: np.ndarray
    phi: np.ndarray
    y: np.ndarray
    s: np.ndarray
    z: np.ndarray


class _Barrier:
    """The barrier problems of one particle problem, and their Newton steps."""

    def __init__(self, problem: Particle) -> None:
        self.problem = problem
        self.layout = Layout(problem.samples)
        self.a_eq, self.b_eq = linear_constraints(problem, self.layout)
        self.system = ObstacleSystem(self.layout, self.a_eq)
        self.free = ~pinned(problem)
        self.size = size_of(problem)

    def point(self, x, phi, s, z, y) -> _Point:
        """The iterate at these unknowns, with its inequalities evaluated on the samples
        that are not pinned."""
        c, samples, gradients = inequality_rows(self.problem, x)
        rows = np.flatnonzero(self.free[samples])
        return _Point(x, phi, s, z, y, c[rows], samples[rows], gradients[rows], rows)

    def residual(self, point: _Point) -> np.ndarray:
        """The equalities' residual ``A v - b`` at the iterate."""
        return self.a_eq @ self.layout.join(point.x, _padded(point.phi)) - self.b_eq

    def newton(self, point, factor, blocks, residual, removed, mu) -> _Step:
        """The step that removes the inequality rows' residual ``removed (q,)``, the
        equalities' ``residual`` and the barrier ``mu``'s complementarity residual,
        with the Newton matrix's ``factor`` and ``blocks`` at ``point``."""
        weights = point.z / point.s
        pull = weights * removed - mu / point.s
        x_gradient = _gathered(point.samples, pull[:, None] * point.gradients, point.x.shape[0])
        dx, dphi, y = self.system.solve(factor, blocks, x_gradient, 2.0 * point.phi, residual)
        ds = np.einsum("qa,qa->q", point.gradients, dx[point.samples]) + removed
        return _Step(dx, dphi, y, ds, -weights * ds - point.z + mu / point.s)


def solve_interior(
    problem: Particle,
    start: np.ndarray,
    max_iterations: int = 100,
    deadline: float | None = None,
) -> InteriorResult:
    """Minimize the force used from the path ``start (n, 3)`` by the interior point.

    The start need not be feasible: its forces are those its dynamics give, and each
    slack starts at its inequality's value, or at ``INTERIOR_CENTRALITY`` of the
    obstacles' size where that is less. The barrier ``mu`` (in objective units) starts
    at ``BARRIER_START`` times the start's objective over the inequalities' count,
    and falls (``mu <- min(mu / 5, mu^1.5)``, in units of the start's objective) each
    time the barrier problem is solved to ``BARRIER_ACCURACY`` of it, down to a tenth
    of ``INTERIOR_GAP`` of the current objective over that count. Each step is taken by
    ``_LineSearch``. The objective is counted at least ``INTERIOR_GAP`` of the start's
    (a flight that needs no force converges too).

    Converged where, at once: every equality holds and every inequality is met to
    ``FEASIBLE_VIOLATION``; the complementarity ``s^T z`` is below ``INTERIOR_GAP`` of
    the objective; and the stationarity residual is below ``INTERIOR_STATIONARITY`` of
    the objective's gradient. Past ``deadline`` (``time.perf_counter``) it stops after
    the iteration it is in, with ``time_limited`` set.
    """
    n, h = problem.samples, problem.step
    g = np.asarray(problem.gravity, dtype=float)
    began = time.perf_counter()
    barrier = _Barrier(problem)
    setup = time.perf_counter() - began
    x = np.asarray(start, dtype=float).copy()
    phi = x[2:] - 2 * x[1:-1] + x[:-2] - h * h * g
    point = barrier.point(x, phi, None, None, np.zeros(barrier.system.rows))
    count, size = max(point.c.size, 1), barrier.size
    unit = max(float(np.sum(phi**2)), np.finfo(float).tiny)  # the objective's scale
    mu = BARRIER_START * unit / count
    point.s = np.maximum(point.c, INTERIOR_CENTRALITY * size)
    point.z = mu / point.s
    search = _LineSearch(barrier)
    dynamics = DIM * (n - 2)
    moving_tolerance = DYNAMICS_VIOLATION * h * h * np.linalg.norm(g)
    force_floor = INTERIOR_GAP * 2.0 * np.sqrt(unit / max(n - 2, 1))
    history = [x.copy()]
    iterations, converged, limited = 0, False, False
    while True:
        residual = barrier.residual(point)
        # the objective and its gradient's size, at least a share of the start's: a
        # flight that needs no force converges too
        objective = max(float(np.sum(point.phi**2)), INTERIOR_GAP * unit)
        scale = max(2.0 * np.abs(point.phi).max(initial=0.0), force_floor)
        stationarity = _stationarity(barrier.system, point) / scale
        # the dynamics rows' residual as a share of the gradient, or of their round-off
        moving = np.abs(residual[:dynamics]).max(initial=0.0) / max(
            scale, moving_tolerance / INTERIOR_STATIONARITY
        )
        fixed = np.abs(residual[dynamics:]).max(initial=0.0)
        primal = max(moving, fixed / size, np.abs(point.c - point.s).max(initial=0.0) / size)
        feasible = (
            moving <= INTERIOR_STATIONARITY
            and fixed <= FEASIBLE_VIOLATION
            and (-point.c).max(initial=0.0) <= FEASIBLE_VIOLATION
        )
        gap = float(point.s @ point.z)
        if feasible and gap <= INTERIOR_GAP * objective and stationarity <= INTERIOR_STATIONARITY:
            converged = True
            break
        if iterations >= max_iterations:
            break
        if past(deadline):
            limited = True
            break
        centrality = np.abs(point.s * point.z - mu).max(initial=0.0) / unit
        if max(stationarity, primal, centrality * count) <= BARRIER_ACCURACY * mu * count / unit:
            least = 0.1 * INTERIOR_GAP * objective / count
            mu = max(least, min(mu / 5.0, unit * (mu / unit) ** 1.5))
        iterations += 1
        fraction = max(BOUNDARY_FRACTION, 1.0 - mu * count / unit)
        point = search.step(point, residual, mu, fraction)
        history.append(point.x.copy())
    return InteriorResult(
        point.x, _padded(point.phi), iterations, converged, limited, history, setup
    )


class _LineSearch:
    """The step of each iteration along the Newton direction.

    A step is taken where the exact L1 merit (the barrier objective plus a penalty
    times the infeasibility) falls by Armijo's share of its slope, or, within
    ``INFEASIBILITY_GROWTH`` of the first iterate's infeasibility, where the
    infeasibility or the barrier objective falls by ``FILTER_SHARE`` of the penalized
    infeasibility (a filter of one entry, after Fletcher and Leyffer). Where the full
    step is refused, a second-order correction (for the constraints' curvature, which
    the Newton matrix leaves out) is tried, then the step is halved, up to
    ``MAX_BACKTRACKS`` times. The multipliers take the longest step to the boundary,
    then each ``s_i z_i`` is kept within ``CENTRALITY_SPREAD`` of ``mu``.
    """

    def __init__(self, barrier: _Barrier) -> None:
        self.barrier = barrier
        self.penalty = 0.0
        self.ceiling = np.inf

    def step(self, point: _Point, residual: np.ndarray, mu: float, fraction: float) -> _Point:
        """The next iterate from ``point``, whose equalities' residual is ``residual``,
        for the barrier ``mu`` and the fraction to the boundary ``fraction``."""
        barrier = self.barrier
        weights = point.z / point.s
        r_in = point.c - point.s
        step, factor, blocks = self._direction(point, residual, r_in, mu, weights)
        longest = _boundary(point.s, step.s, fraction)
        infeasibility = float(np.abs(r_in).sum() + np.abs(residual).sum())
        if self.ceiling == np.inf:
            self.ceiling = INFEASIBILITY_GROWTH * max(infeasibility, barrier.size)
        descent = 2.0 * float(point.phi.ravel() @ step.phi.ravel())
        descent -= mu * float(np.sum(step.s / point.s))
        if infeasibility > 0:
            curvature = _model_curvature(step, blocks)
            needed = (descent + curvature / 2.0) / ((1.0 - PENALTY_SHARE) * infeasibility)
            self.penalty = max(self.penalty, needed)
        before = (_barrier(point.phi, point.s, mu), infeasibility)
        slope = descent - self.penalty * infeasibility

        def tried(step, alpha):
            return self._tried(
                point, step, alpha, residual, mu, before, slope * min(alpha, longest)
            )

        alpha = longest
        trial, accepted = tried(step, alpha)
        if not accepted:
            removed = longest * r_in + trial.c - (point.s + longest * step.s)
            corrected = barrier.newton(point, factor, blocks, residual, removed, mu)
            corrected_alpha = _boundary(point.s, corrected.s, fraction)
            corrected_trial, accepted = tried(corrected, corrected_alpha)
            if accepted:
                step, alpha, trial = corrected, corrected_alpha, corrected_trial
        for _ in range(MAX_BACKTRACKS):
            if accepted:
                break
            alpha /= 2.0
            trial, accepted = tried(step, alpha)
        dual = _boundary(point.z, step.z, fraction)
        moved = point.z + dual * step.z
        trial.z = np.clip(
            moved, mu / (CENTRALITY_SPREAD * trial.s), CENTRALITY_SPREAD * mu / trial.s
        )
        trial.y = point.y + dual * (step.y - point.y)
        return trial

    def _direction(self, point, residual, r_in, mu, weights):
        """The Newton step ``(step, factor, blocks)``: with the spheres' curvature in the
        Lagrangian's Hessian (``-sum z_j Hess c_j``, which the reduced Hessian of a
        flight wrapped round a sphere needs for a fast rate) where the model stays convex
        along the step (its curvature there at least ``CURVATURE_SHARE`` of the one
        without), else without it (Gauss-Newton, positive semi-definite)."""
        barrier, problem = self.barrier, self.barrier.problem
        system = barrier.system
        if problem.spheres:
            curvature = -inequality_curvature(problem, point.x, point.rows, point.z)
            try:
                factor, blocks = system.factor(point.samples, point.gradients, weights, curvature)
                step = barrier.newton(point, factor, blocks, residual, r_in, mu)
            except np.linalg.LinAlgError:
                step = None
            if step is not None:
                gauss = _model_curvature(step, blocks - curvature)
                if _model_curvature(step, blocks) >= CURVATURE_SHARE * gauss:
                    return step, factor, blocks
        factor, blocks = system.factor(point.samples, point.gradients, weights)
        return barrier.newton(point, factor, blocks, residual, r_in, mu), factor, blocks

    def _tried(self, point, step, alpha, residual, mu, before, predicted):
        """The iterate ``alpha`` along ``step`` (its multipliers not yet moved), and
        whether the line search takes it; ``before`` is the barrier objective and the
        infeasibility at ``point``, ``predicted`` the merit's first-order change.

        A slack below its inequality's value there is raised to it (a slack reset, the
        least merit for the slack given the path): round an obstacle the inequality
        grows faster than its linearization, and a path that clears it by more than
        the step foresaw is no infeasibility."""
        trial = self.barrier.point(
            point.x + alpha * step.x, point.phi + alpha * step.phi, None, point.z, point.y
        )
        trial.s = np.maximum(point.s + alpha * step.s, trial.c)
        barrier_before, infeasibility = before
        barrier = _barrier(trial.phi, trial.s, mu)
        infeasible = np.abs(trial.c - trial.s).sum() + (1.0 - alpha) * np.abs(residual).sum()
        merit_before = barrier_before + self.penalty * infeasibility
        falls = barrier + self.penalty * infeasible <= merit_before + ARMIJO * predicted
        filtered = infeasible <= self.ceiling and (
            infeasible <= (1.0 - FILTER_SHARE) * infeasibility
            or barrier <= barrier_before - FILTER_SHARE * self.penalty * infeasibility
        )
        return trial, bool(falls or filtered)


def pinned(problem: Particle) -> np.ndarray:
    """``(n,)``: whether each sample's position is fixed by the position and velocity
    constraints alone (a position on the sample, or a velocity on it or the one
    before whose other sample is fixed). An inequality there is a constant, and with
    its row beside the equalities' that fix the sample, the Newton matrix would lose
    rank as its slack reaches zero (a start on the floor)."""
    fixed = np.zeros(problem.samples, dtype=bool)
    for t, _ in problem.positions:
        weights = problem.weights(t)
        if len(weights) == 1:
            fixed[weights[0][0]] = True
    links = []
    for t, _ in problem.velocities:
        weights = problem.weights(t)
        if len(weights) == 1:
            k = max(weights[0][0], 1)
            links.append((k - 1, k))
    changed = True
    while changed:
        changed = False
        for a, b in links:
            if fixed[a] != fixed[b]:
                fixed[a] = fixed[b] = changed = True
    return fixed


def _padded(phi):
    """``(n, 3)`` forces, zero at both ends, of the interior ones ``(n - 2, 3)``."""
    return np.concatenate([np.zeros((1, DIM)), phi, np.zeros((1, DIM))])


def _stationarity(system, point):
    """``|grad F - A^T y - J^T z|_inf`` at the iterate."""
    force = 2.0 * point.phi.ravel() - system.a_f.T @ point.y
    position = -(system.a_x.T @ point.y).reshape(-1, DIM)
    position -= _gathered(point.samples, point.z[:, None] * point.gradients, position.shape[0])
    return max(np.abs(force).max(initial=0.0), np.abs(position).max(initial=0.0))


def _gathered(samples, values, n):
    """``(n, 3)``: the sums of the rows ``values (q, 3)`` by their ``samples (q,)``."""
    return np.stack([np.bincount(samples, values[:, a], minlength=n) for a in range(DIM)], 1)


def _model_curvature(step, blocks):
    """``d^T H d`` of the Newton model along ``step``: the forces' ``2 |dphi|^2`` and each
    sample's ``dx^T B dx`` with its block ``B`` of ``blocks (n, 3, 3)``."""
    positions = np.einsum("na,nab,nb->", step.x, blocks, step.x)
    return 2.0 * float(np.sum(step.phi**2)) + float(positions)


def _barrier(phi, s, mu):
    """The barrier problem's objective: the force used, less ``mu`` times the slacks'
    logarithms."""
    return float(np.sum(phi**2)) - mu * float(np.sum(np.log(s)))


def _boundary(value, step, fraction):
    """The largest ``alpha <= 1`` with ``value + alpha step >= (1 - fraction) value``."""
    shrinking = step < 0
    if not shrinking.any():
        return 1.0
    with np.errstate(over="ignore"):  # a step of denormals: no bound, as no step
        return float(min(1.0, fraction * np.min(-value[shrinking] / step[shrinking])))
