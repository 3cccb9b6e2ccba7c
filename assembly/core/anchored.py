"""A problem whose free parameters are pulled toward their starts.

``Anchored`` adds one residual row per free parameter, ``w (q - q_start) / (upper -
lower)`` (an unbounded parameter's span is its typical size): moving a parameter
across its whole range costs ``w^2`` of energy (squared length units). A parameter whose
start is a default (``Parameter.start_given`` false) is pulled by
``DEFAULT_START_SHARE`` of that, so that the starts a user chose decide; a field fit is
not pulled, since it takes up what the others leave. Where the
constraints leave the parameters a family of solutions (two elbow angles that trade
against a length, say), the anchored problem has one, near the starts; where they fix
the parameters, it moves its solution by about ``w^2`` over the constraints'
stiffness, which the exact solve that follows takes back.
"""

import numpy as np
import scipy.sparse as sp

from assembly.core.problem import Problem
from assembly.core.state import State

DEFAULT_START_SHARE = 0.1  # of the pull, on a parameter whose start is a default


class Anchored:
    """``problem`` with its free parameters pulled toward their start values by a
    weight ``weight`` (length units), those of field-fit parts excepted (they take up
    what the others leave); every other member is the problem's.

    ``pull (k, n)`` is the pull's rows' Jacobian: one row per pulled parameter, its
    weight over its span in that parameter's column.
    """

    def __init__(self, problem: Problem, weight: float) -> None:
        self.problem = problem
        field_fit = np.array(
            [problem.parts[i].shape.field_fit for i in problem.parameter_part], dtype=bool
        )
        free = problem.parameter_free & ~field_fit
        self._free = free
        self._centre = problem.initial_state().parameters[free]
        span = problem.upper[free] - problem.lower[free]
        typical = problem.variable_scale()[problem.parameter_column[free]]
        given = np.array([problem.parameters[k].start_given for k in np.flatnonzero(free)])
        share = np.where(given, 1.0, DEFAULT_START_SHARE)
        self._scale = weight * share / np.where(np.isfinite(span), span, typical)
        count = int(free.sum())
        self.pull = sp.csr_matrix(
            (self._scale, (np.arange(count), problem.parameter_column[free])),
            shape=(count, problem.size),
        )

    def __getattr__(self, name: str):
        return getattr(self.problem, name)

    def pull_rows(self, state: State) -> np.ndarray:
        """``(k,)``: the pull's residual rows at ``state`` (length units)."""
        return self._scale * (state.parameters[self._free] - self._centre)

    def evaluate(self, state: State) -> tuple[np.ndarray, sp.csr_matrix]:
        """The problem's ``(r, J)`` with the pull's rows below."""
        residual, jacobian = self.problem.evaluate(state)
        return np.concatenate([residual, self.pull_rows(state)]), sp.vstack(
            [jacobian, self.pull], format="csr"
        )

    def residual(self, state: State) -> np.ndarray:
        """The problem's residual with the pull's rows below."""
        return np.concatenate([self.problem.residual(state), self.pull_rows(state)])

    def jacobian(self, state: State) -> sp.csr_matrix:
        """The Jacobian of ``residual``."""
        return self.evaluate(state)[1]

    def energy(self, state: State) -> float:
        """``|r|^2`` with the pull."""
        residual = self.residual(state)
        return float(residual @ residual)

    def gradient(self, state: State) -> np.ndarray:
        """``2 J^T r`` with the pull."""
        residual, jacobian = self.evaluate(state)
        return 2.0 * (jacobian.T @ residual)
