"""Gauss-Newton / Levenberg-Marquardt on the sparse normal equations.

Each iteration solves ``(J^T J + lambda D) delta = -J^T r`` with Marquardt's scaling
``D = diag(J^T J)`` (floored, see below) and accepts
the step when the energy falls. The damping follows the residual,
``lambda = mu |r| / |r_0|`` (Fan & Yuan's choice), with ``mu`` adapted by the gain ratio
``rho`` of actual to predicted reduction: times 4 when ``rho < 1/4``, a quarter when
``rho > 3/4``, never below ``min_damping``. Damping that vanishes with the residual
keeps quadratic convergence where the Jacobian is singular at the solution (free spins,
singular loops, lengths that trade against each other) and on chains whose stiffness
spans many orders of magnitude, while exact symmetries get no roundoff-sized steps
amplified by a tiny damping. A step that predicts no decrease ends the run only where
the damping is at least ``RESOLVED_DAMPING``: below it a singular system's step may be
round-off noise along the free directions, and the damping is raised to it first.

The scaling ``D`` is floored, in scaled units (part sizes and radians), at a hundredth
of the stiffest entry of the same part's block. Unfloored, a freedom that the terms
hardly see (a seated face sliding in its plane, once the face is level) gets a
damping near zero, and the step, which damping makes ``D``-orthogonal rather than
orthogonal to the free directions, sends the part far along them.

No step turns an angle (a part's rotation component, a free angle) by more than
``MAX_TURN``: the step is shortened, its direction kept. Rotations are where the
residuals are far from linear; a Gauss-Newton step that turns a chain of parts by a
large angle at once lands them on a bound or on a far branch of a loop, where a
shorter one follows the loop's closure.

Each step also takes its geodesic acceleration (Transtrum and Sethna): ``a`` from the
same factored system with the residuals' second derivative along the step (a finite
difference, one more residual evaluation) on the right, added as ``a / 2`` where it is
small beside the step and lowers the energy. In a curved valley (a chain of parts
turning together, where the rotations make every pose's step second order in the
others) it follows the curve that the plain step cuts.

Unknowns with bounds (free parameters) are projected: the retraction clips them, and
an unknown at a bound that the step would cross is held there for the iteration (its
column of ``J`` dropped), so that the others settle with it at the bound.

The linear solve is a sparse direct factorization (SuperLU) up to ``direct_limit``
unknowns and preconditioned conjugate gradients (block-Jacobi on 6x6 pose blocks)
above it; ``linear_solver`` forces one.
"""

from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from assembly.solvers.base import Counted, Iterate, Stop
from assembly.solvers.protocols import Options, Problem, State
from assembly.solvers.result import Termination
from energies.tolerances import (
    ACCELERATION_STEP,
    BLOCK_FLOOR,
    CG_TOLERANCE,
    INITIAL_DAMPING,
    MAX_ACCELERATION,
    MAX_TURN,
    MIN_DAMPING,
    NO_PREDICTED_DECREASE,
    RESOLVED_DAMPING,
    SCALING_FLOOR,
    TINY,
)


class LevenbergMarquardt:
    name = "newton"
    takes_hard = False
    options: Options = {
        "damping": INITIAL_DAMPING,
        "min_damping": MIN_DAMPING,
        "linear_solver": "auto",
        "direct_limit": 2_000_000,
        "max_rejections": 30,
    }

    def init_state(self, problem: Counted, state: State, options: Options) -> Iterate:
        if options["linear_solver"] not in ("auto", "direct", "cg"):
            raise ValueError("newton: linear_solver is 'auto', 'direct' or 'cg'")
        iterate = problem.iterate(state)
        iterate.memory.update(damping=options["damping"], start_norm=np.sqrt(iterate.energy))
        return iterate

    def update(self, problem: Counted, iterate: Iterate, options: Options) -> Iterate:
        jac = iterate.jacobian
        rhs = -(jac.T @ iterate.residual)
        if hasattr(problem, "at_bounds"):
            held = problem.at_bounds(iterate.state, rhs)
            if held.any():
                jac = jac @ sp.diags((~held).astype(float))
                rhs = np.where(held, 0.0, rhs)
        normal = (jac.T @ jac).tocsr()
        scaling = marquardt_scaling(problem, normal)
        mu = iterate.memory["damping"]
        angular = problem.angular()
        relative = np.sqrt(iterate.energy) / max(iterate.memory["start_norm"], TINY)
        for _ in range(options["max_rejections"]):
            lam = mu * relative
            solve = factored(normal + sp.diags(lam * scaling), options)
            delta = solve(rhs)
            turn = np.abs(delta[angular]).max(initial=0.0)
            if turn > MAX_TURN:
                delta = delta * (MAX_TURN / turn)
            predicted = float(2.0 * rhs @ delta - delta @ (normal @ delta))
            delta, state, energy = _best_step(
                problem, iterate, delta, accelerated(problem, iterate, jac, delta, solve)
            )
            actual = iterate.energy - energy
            rho = actual / predicted if predicted > 0 else -1.0
            accepted = rho > 0.25 or actual > 0
            if accepted and np.isfinite(energy):
                if rho > 0.75:
                    mu = max(mu / 4.0, options["min_damping"])
                elif rho <= 0.25:
                    mu *= 4.0
                candidate = problem.iterate(state, counted=True)
                candidate.memory.update(damping=mu, start_norm=iterate.memory["start_norm"])
                candidate.step = float(np.linalg.norm(delta / problem.variable_scale()))
                return candidate
            if predicted <= NO_PREDICTED_DECREASE * max(iterate.energy, TINY):
                if lam >= RESOLVED_DAMPING:
                    break  # a well-posed step that predicts no decrease: a minimum
                mu = max(mu, RESOLVED_DAMPING / max(relative, TINY))
            mu *= 4.0
        raise Stop(Termination.SMALL_STEP, "no damped Gauss-Newton step lowers the energy")


def marquardt_scaling(problem: Problem, normal: sp.csr_matrix) -> np.ndarray:
    """``(n,)`` diagonal ``D`` of the damping: ``diag(J^T J)``, floored per block (see above)."""
    scale = problem.variable_scale()
    scaled = normal.diagonal() * scale**2
    sizes = problem.block_sizes()
    block = np.repeat(np.arange(sizes.size), sizes)
    block_max = np.zeros(sizes.size)
    np.maximum.at(block_max, block, scaled)
    floor = np.maximum(
        BLOCK_FLOOR * block_max[block], SCALING_FLOOR * max(float(scaled.max(initial=0.0)), TINY)
    )
    return np.maximum(scaled, floor) / scale**2


def _best_step(
    problem: Counted, iterate: Iterate, delta: np.ndarray, acceleration: np.ndarray
) -> tuple[np.ndarray, State, float]:
    """``(step, state, energy)``: the step with its geodesic acceleration where that
    lowers the energy, else the step alone."""
    if acceleration.any():
        step = delta + acceleration
        state = problem.retract(iterate.state, step)
        energy = problem.energy(state)
        if energy < iterate.energy:
            return step, state, energy
    state = problem.retract(iterate.state, delta)
    return delta, state, problem.energy(state)


def accelerated(
    problem: Counted,
    iterate: Iterate,
    jac: sp.csr_matrix,
    delta: np.ndarray,
    solve: Callable[[np.ndarray], np.ndarray],
) -> np.ndarray:
    """``(n,)`` the geodesic acceleration's half of a step ``delta``: the correction
    ``a / 2`` with ``(J^T J + lambda D) a = -J^T r''``, ``r''`` the residuals' second
    derivative along ``delta`` by a finite difference; zero where it is not at most
    ``MAX_ACCELERATION`` of the step."""
    h = ACCELERATION_STEP
    ahead = problem.residual(problem.retract(iterate.state, h * delta))
    second = (2.0 / h) * ((ahead - iterate.residual) / h - jac @ delta)
    acceleration = solve(-(jac.T @ second))
    size = float(np.linalg.norm(delta / problem.variable_scale()))
    if not np.all(np.isfinite(acceleration)) or not size:
        return np.zeros_like(delta)
    if np.linalg.norm(acceleration / problem.variable_scale()) > MAX_ACCELERATION * size:
        return np.zeros_like(delta)
    return 0.5 * acceleration


def factored(matrix: sp.spmatrix, options: Options) -> Callable[[np.ndarray], np.ndarray]:
    """``rhs -> x`` solving a sparse symmetric positive definite system by the configured
    method (one factorization for every right-hand side where direct)."""
    method = options["linear_solver"]
    if method == "auto":
        method = "direct" if matrix.shape[0] <= options["direct_limit"] else "cg"
    if method == "direct":
        return spla.splu(matrix.tocsc(), permc_spec="MMD_AT_PLUS_A").solve
    preconditioner = _block_jacobi(matrix)

    def conjugate_gradients(rhs: np.ndarray) -> np.ndarray:
        solution, info = spla.cg(
            matrix, rhs, rtol=CG_TOLERANCE, maxiter=10 * matrix.shape[0], M=preconditioner
        )
        if info < 0:
            raise Stop(Termination.FAILED, "conjugate gradients broke down")
        return solution

    return conjugate_gradients


def _block_jacobi(matrix, block=6):
    """Inverse of the 6x6 diagonal blocks (2x2 and 1x1 at the tail) as a linear operator."""
    n = matrix.shape[0]
    full = n // block * block
    dense = matrix.tocsr()
    starts = np.arange(0, full, block)
    shape = (starts.size, block, block)
    rows = np.broadcast_to(starts[:, None, None] + np.arange(block)[:, None], shape)
    cols = np.broadcast_to(starts[:, None, None] + np.arange(block)[None, :], shape)
    blocks = np.asarray(dense[rows.ravel(), cols.ravel()]).reshape(-1, block, block)
    inverse = np.linalg.inv(blocks + TINY * np.eye(block))
    tail = dense.diagonal()[full:]
    tail = np.where(tail != 0, 1.0 / np.where(tail != 0, tail, 1.0), 1.0)

    def apply(x):
        x = np.asarray(x).ravel()
        head = np.einsum("bij,bj->bi", inverse, x[:full].reshape(-1, block)).ravel()
        return np.concatenate([head, tail * x[full:]])

    return spla.LinearOperator(matrix.shape, matvec=apply)
