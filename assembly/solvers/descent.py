"""Steepest descent and nonlinear conjugate gradient on the pose manifold.

Both are first-order methods, preconditioned by the Gauss-Newton blocks of the
unknowns (``preconditioner="blocks"``, the default): the metric is
``M = B + e diag(1 / scale^2)`` with ``B`` the 6x6 block of ``J^T J`` of each free
part (2x2 of each surface parameter pair) and ``e`` a millionth of its mean scaled
curvature, so that each part moves as if alone and millimetres, radians and stiff
or weak terms do not fight. The steepest-descent direction is ``-M^-1 g``.
``preconditioner="incomplete"`` takes an incomplete LU factorization of all of
``J^T J + e diag(1 / scale^2)`` (drop tolerance 1e-4) instead: it couples the parts,
so that long chains converge in tens of iterations instead of thousands, and it is
exact, and the method Gauss-Newton with a line search, where nothing is dropped.
``preconditioner="none"`` uses the scaled metric ``M = diag(1 / scale^2)`` alone.
Each step starts at the minimizer of the Gauss-Newton model along the direction and
backtracks (Armijo) from there.
"""

from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from assembly.solvers.base import Counted, Iterate, Stop, armijo, model_step
from assembly.solvers.protocols import Options, Problem, State
from assembly.solvers.result import Termination
from energies.tolerances import ILU_DROP, METRIC_FLOOR, TINY

PRECONDITIONERS = ("blocks", "incomplete", "none")


def check_preconditioner(name: str, options: Options) -> None:
    """Raise ValueError where the options name no known preconditioner."""
    if options["preconditioner"] not in PRECONDITIONERS:
        raise ValueError(
            f"{name}: preconditioner is one of {', '.join(PRECONDITIONERS)}, "
            f"got {options['preconditioner']!r}"
        )


def metric_inverse(
    problem: Problem, iterate: Iterate, options: Options
) -> Callable[[np.ndarray], np.ndarray]:
    """A function ``g (n,) -> M^-1 g`` of the method's metric at ``iterate``."""
    inverse_scale = problem.variable_scale() ** 2
    if options["preconditioner"] == "none":
        return lambda gradient: inverse_scale * gradient
    normal = (iterate.jacobian.T @ iterate.jacobian).tocoo()
    curvature = normal.diagonal() * inverse_scale
    floor = METRIC_FLOOR * max(float(curvature.mean()) if curvature.size else 0.0, TINY)
    if options["preconditioner"] == "incomplete":
        matrix = sp.csc_matrix(normal) + sp.diags(floor / inverse_scale)
        return spla.spilu(
            matrix, drop_tol=ILU_DROP, fill_factor=4, permc_spec="MMD_AT_PLUS_A"
        ).solve
    sizes = problem.block_sizes()
    block = np.repeat(np.arange(sizes.size), sizes)
    inside = block[normal.row] == block[normal.col]
    diagonal_blocks = sp.csc_matrix(
        (normal.data[inside], (normal.row[inside], normal.col[inside])), shape=normal.shape
    )
    factor = spla.splu(diagonal_blocks + sp.diags(floor / inverse_scale), permc_spec="NATURAL")
    return factor.solve


class SteepestDescent:
    name = "sd"
    takes_hard = False
    options: Options = {"preconditioner": "blocks"}

    def init_state(self, problem: Counted, state: State, options: Options) -> Iterate:
        check_preconditioner(self.name, options)
        return problem.iterate(state)

    def update(self, problem: Counted, iterate: Iterate, options: Options) -> Iterate:
        direction = -metric_inverse(problem, iterate, options)(iterate.gradient)
        new, _ = armijo(problem, iterate, direction, model_step(iterate, direction))
        return new


class ConjugateGradient:
    """Polak-Ribiere+ (``beta="pr"``, the default) or Fletcher-Reeves (``beta="fr"``).

    In the metric ``M`` of the module: ``beta = g^T M^-1 (g - g_old) / g_old^T M^-1 g_old``
    (PR+, floored at 0). The direction restarts along the steepest descent every
    ``restart`` iterations (default: the number of unknowns) and whenever it stops
    being a descent direction.
    """

    name = "cg"
    takes_hard = False
    options: Options = {"beta": "pr", "restart": None, "preconditioner": "blocks"}

    def init_state(self, problem: Counted, state: State, options: Options) -> Iterate:
        if options["beta"] not in ("pr", "fr"):
            raise ValueError(f"cg: beta is 'pr' or 'fr', got {options['beta']!r}")
        check_preconditioner(self.name, options)
        iterate = problem.iterate(state)
        iterate.memory.update(direction=None, since_restart=0)
        return iterate

    def update(self, problem: Counted, iterate: Iterate, options: Options) -> Iterate:
        preconditioned = metric_inverse(problem, iterate, options)(iterate.gradient)
        steepest = -preconditioned
        previous = iterate.memory["direction"]
        restart_every = options["restart"] or problem.size
        direction = steepest
        since_restart = 0
        if previous is not None and iterate.memory["since_restart"] < restart_every:
            old_gradient, old_preconditioned = iterate.memory["gradient"]
            denominator = float(old_gradient @ old_preconditioned)
            if options["beta"] == "pr":
                beta = float(preconditioned @ (iterate.gradient - old_gradient))
                beta = max(0.0, beta / denominator)
            else:
                beta = float(iterate.gradient @ preconditioned) / denominator
            candidate = steepest + beta * previous
            if candidate @ iterate.gradient < 0:
                direction = candidate
                since_restart = iterate.memory["since_restart"] + 1
        try:
            new, _ = armijo(problem, iterate, direction, model_step(iterate, direction))
        except Stop:
            if direction is steepest:
                raise
            new, _ = armijo(problem, iterate, steepest, model_step(iterate, steepest))
            direction, since_restart = steepest, 0
        if not np.isfinite(new.energy):
            raise Stop(Termination.FAILED, "the energy is not finite")
        new.memory.update(
            direction=direction,
            gradient=(iterate.gradient, preconditioned),
            since_restart=since_restart,
        )
        return new
