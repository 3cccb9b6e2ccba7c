"""Least-squares problems that are not assemblies: a vector of unknowns, ``x <- x + delta``."""

import numpy as np
import scipy.sparse as sp


class VectorProblem:
    """``E(x) = |r(x)|^2`` over ``x`` in R^n with the plain retraction.

    Parameters
    ----------
    residual : callable ``x (n,) -> r (N,)``
    jacobian : callable ``x (n,) -> J (N, n)`` (dense or sparse)
    start : (n,) float
    """

    has_hard = False

    def __init__(self, residual, jacobian, start):
        self._residual = residual
        self._jacobian = jacobian
        self.start = np.asarray(start, dtype=float)
        self.size = self.start.size

    def initial_state(self):
        return self.start.copy()

    def retract(self, state, delta):
        return state + delta

    def retraction_jacobian(self, delta):
        return sp.identity(self.size, format="csr")

    def evaluate(self, state):
        return self.residual(state), sp.csr_matrix(self._jacobian(state))

    def residual(self, state):
        return np.asarray(self._residual(state), dtype=float)

    def variable_scale(self):
        return np.ones(self.size)

    def block_sizes(self):
        """Every unknown its own block: no structure to exploit."""
        return np.ones(self.size, dtype=np.int64)

    def instance_residuals(self, state):
        return [np.abs(self._residual(state))]


def rosenbrock(start=(-1.2, 1.0)):
    """The 2D Rosenbrock function as residuals ``(10 (y - x^2), 1 - x)``; minimum at (1, 1)."""
    return VectorProblem(
        lambda p: np.array([10.0 * (p[1] - p[0] ** 2), 1.0 - p[0]]),
        lambda p: np.array([[-20.0 * p[0], 10.0], [-1.0, 0.0]]),
        start,
    )
