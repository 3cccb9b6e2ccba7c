"""Least-squares problems that are not assemblies: a vector of unknowns, ``x <- x + delta``."""

from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt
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

    def __init__(
        self,
        residual: Callable[[np.ndarray], npt.ArrayLike],
        jacobian: Callable[[np.ndarray], Any],
        start: npt.ArrayLike,
    ) -> None:
        self._residual = residual
        self._jacobian = jacobian
        self.start = np.asarray(start, dtype=float)
        self.size = self.start.size

    def initial_state(self) -> np.ndarray:
        return self.start.copy()

    def retract(self, state: np.ndarray, delta: np.ndarray) -> np.ndarray:
        return state + delta

    def retraction_jacobian(self, delta: np.ndarray) -> sp.csr_matrix:
        return sp.identity(self.size, format="csr")

    def evaluate(self, state: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
        return self.residual(state), sp.csr_matrix(self._jacobian(state))

    def residual(self, state: np.ndarray) -> np.ndarray:
        return np.asarray(self._residual(state), dtype=float)

    def variable_scale(self) -> np.ndarray:
        return np.ones(self.size)

    def angular(self) -> np.ndarray:
        """No unknown is an angle: a vector problem has no rotations."""
        return np.zeros(self.size, dtype=bool)

    def block_sizes(self) -> np.ndarray:
        """Every unknown its own block: no structure to exploit."""
        return np.ones(self.size, dtype=np.int64)

    def instance_residuals(self, state: np.ndarray) -> list[np.ndarray]:
        return [np.abs(self._residual(state))]


def rosenbrock(start: npt.ArrayLike = (-1.2, 1.0)) -> VectorProblem:
    """The 2D Rosenbrock function as residuals ``(10 (y - x^2), 1 - x)``; minimum at (1, 1)."""
    return VectorProblem(
        lambda p: np.array([10.0 * (p[1] - p[0] ** 2), 1.0 - p[0]]),
        lambda p: np.array([[-20.0 * p[0], 10.0], [-1.0, 0.0]]),
        start,
    )
