"""What the solvers need of a problem, and what a solver is.

A problem is a least-squares problem with a retraction: ``E(x) = |r(x)|^2`` over states
that only the problem reads (a ``core.problem.State``, a vector), moved by increments
``delta (n,)`` in the tangent space. Hard constraints and bounds are further protocols,
which the solvers ask for by ``has_hard`` and by the presence of their methods.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
import scipy.sparse as sp

if TYPE_CHECKING:
    from assembly.core.state import Constraints
    from assembly.solvers.base import Counted, Iterate

State = Any  # a problem's own configuration: only its problem reads it
Options = dict[str, Any]  # the shared options (``base.DEFAULTS``) and a method's own


@runtime_checkable
class Problem(Protocol):
    """The least-squares problem every method takes."""

    @property
    def size(self) -> int:
        """Number of unknowns ``n``."""
        ...

    @property
    def has_hard(self) -> bool:
        """Whether the problem has hard constraints (``ConstrainedProblem``)."""
        ...

    def initial_state(self) -> State:
        """The state to start from."""
        ...

    def retract(self, state: State, delta: np.ndarray) -> State:
        """The state moved by an increment ``delta (n,)``."""
        ...

    def retraction_jacobian(self, delta: np.ndarray) -> sp.csr_matrix:
        """``(n, n)``: increments at ``retract(s, delta)`` per unit change of ``delta``."""
        ...

    def evaluate(self, state: State) -> tuple[np.ndarray, sp.csr_matrix]:
        """The residual ``r (N,)`` and its Jacobian ``J (N, n)``."""
        ...

    def residual(self, state: State) -> np.ndarray:
        """The residual ``r (N,)`` alone, for trial steps."""
        ...

    def variable_scale(self) -> np.ndarray:
        """``(n,)`` typical size of each unknown (lengths in part sizes, radians 1)."""
        ...

    def angular(self) -> np.ndarray:
        """``(n,)`` bool: the unknowns that are angles (radians)."""
        ...

    def block_sizes(self) -> np.ndarray:
        """Sizes of the unknowns' blocks in column order, ``(B,)`` int."""
        ...

    def instance_residuals(self, state: State) -> list[np.ndarray]:
        """Per term, the norm of each instance's residual."""
        ...


@runtime_checkable
class ConstrainedProblem(Problem, Protocol):
    """A problem with hard constraints ``c_eq = 0``, ``c_in >= 0``."""

    def constraints(self, state: State, jacobian: bool = True) -> Constraints:
        """The hard constraints at a state, with their Jacobians unless ``jacobian`` is false."""
        ...


@runtime_checkable
class BoundedProblem(Problem, Protocol):
    """A problem with bounds on some unknowns (free parameters)."""

    def project_gradient(self, state: State, gradient: np.ndarray) -> np.ndarray:
        """The gradient ``(n,)`` less its components that point out of the bounds."""
        ...

    def at_bounds(self, state: State, direction: np.ndarray) -> np.ndarray:
        """``(n,)`` bool: the unknowns at a bound that ``direction (n,)`` would cross."""
        ...

    def bound_constraints(self, state: State) -> Constraints:
        """The finite bounds as inequalities."""
        ...


@runtime_checkable
class Solver(Protocol):
    """A method that ``base.run`` drives: a start, then one update per iteration."""

    @property
    def name(self) -> str:
        """The method's name, as ``solve`` takes it."""
        ...

    @property
    def takes_hard(self) -> bool:
        """Whether the method enforces hard constraints."""
        ...

    @property
    def options(self) -> Options:
        """The method's own options and their defaults."""
        ...

    def init_state(self, problem: Counted, state: State, options: Options) -> Iterate:
        """The first iterate, at ``state``."""
        ...

    def update(self, problem: Counted, iterate: Iterate, options: Options) -> Iterate:
        """The next iterate; raises ``base.Stop`` where no progress can be made."""
        ...
