"""Steepest descent and nonlinear conjugate gradient on the pose manifold.

Both work in scaled increments: a translation is measured in units of its part's
size, so that millimetres and radians do not fight. With ``D = diag(scale^2)`` the
steepest-descent direction is ``-D g``. Each step starts at the minimizer of the
Gauss-Newton model along the direction and backtracks (Armijo) from there.
"""

import numpy as np

from assembly.solvers.base import Stop, armijo, model_step
from assembly.solvers.result import Termination


class SteepestDescent:
    name = "sd"
    takes_hard = False
    options = {}

    def init_state(self, problem, state, options):
        return problem.iterate(state)

    def update(self, problem, iterate, options):
        direction = -(problem.variable_scale() ** 2) * iterate.gradient
        new, _ = armijo(problem, iterate, direction, model_step(iterate, direction))
        return new


class ConjugateGradient:
    """Polak-Ribiere+ (``beta="pr"``, the default) or Fletcher-Reeves (``beta="fr"``).

    The direction restarts along the steepest descent every ``restart`` iterations
    (default: the number of unknowns) and whenever it stops being a descent direction.
    """

    name = "cg"
    takes_hard = False
    options = {"beta": "pr", "restart": None}

    def init_state(self, problem, state, options):
        if options["beta"] not in ("pr", "fr"):
            raise ValueError(f"cg: beta is 'pr' or 'fr', got {options['beta']!r}")
        iterate = problem.iterate(state)
        iterate.memory.update(direction=None, since_restart=0)
        return iterate

    def update(self, problem, iterate, options):
        metric = problem.variable_scale() ** 2
        steepest = -metric * iterate.gradient
        previous = iterate.memory["direction"]
        restart_every = options["restart"] or problem.size
        direction = steepest
        since_restart = 0
        if previous is not None and iterate.memory["since_restart"] < restart_every:
            old_gradient = iterate.memory["gradient"]
            denominator = float(old_gradient @ (metric * old_gradient))
            if options["beta"] == "pr":
                beta = float(iterate.gradient @ (metric * (iterate.gradient - old_gradient)))
                beta = max(0.0, beta / denominator)
            else:
                beta = float(iterate.gradient @ (metric * iterate.gradient)) / denominator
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
            direction=direction, gradient=iterate.gradient, since_restart=since_restart
        )
        return new
