"""One entry point for every minimizer: ``solve(problem, method=..., **options)``.

``SOLVERS`` maps method names to solvers; ``nlopt:<ALGORITHM>`` names any nlopt
algorithm. Shared options, honoured by every method: ``tolerance`` (energy, 1e-10),
``max_iterations`` (200), ``gradient_tolerance`` (1e-12), ``step_tolerance`` (1e-14),
``stationary_tolerance`` (1e-6), ``constraint_tolerance`` (1e-10), ``max_escapes``
(stationary points to leave, 4), ``max_seconds`` (none, or ``GLOBAL_SECONDS`` for
nlopt's global algorithms, which have no stopping rule of their own; past it the run
ends with its best state, ``Termination.TIME_LIMIT``) and
``callback`` (called with every ``Iteration``; a true return stops the run);
``base.stopping_test`` and ``base.stalled`` say how they are read. Each method
documents its own.
"""

import difflib
from typing import Any

from assembly.core.limits import GLOBAL_SECONDS
from assembly.solvers.base import run
from assembly.solvers.descent import ConjugateGradient, SteepestDescent
from assembly.solvers.newton import LevenbergMarquardt
from assembly.solvers.nlopt_adapter import NloptSolver, algorithm_names
from assembly.solvers.protocols import Problem, Solver, State
from assembly.solvers.result import Iteration, SolveResult, Termination
from assembly.solvers.sqp import SQP

SOLVERS: dict[str, Solver] = {
    solver.name: solver
    for solver in (SteepestDescent(), ConjugateGradient(), LevenbergMarquardt(), SQP())
}

__all__ = [
    "SOLVERS",
    "Iteration",
    "SolveResult",
    "Termination",
    "method_names",
    "solve",
    "time_limit",
]


def time_limit(method: str, max_seconds: float | None = None) -> float | None:
    """``max_seconds``, or where it is ``None`` the default of ``method``:
    ``GLOBAL_SECONDS`` for a global nlopt algorithm, else none."""
    if max_seconds is not None:
        return max_seconds
    solver = get_solver(method)
    return GLOBAL_SECONDS if getattr(solver, "global_", False) else None


def method_names() -> list[str]:
    """The names of the methods that ``solve`` takes."""
    return [*SOLVERS, "nlopt:<ALGORITHM>"]


def get_solver(method: str) -> Solver | NloptSolver:
    """The solver of a method name; ValueError with the closest name for a typo."""
    if method in SOLVERS:
        return SOLVERS[method]
    if method.startswith("nlopt:"):
        algorithm = method.split(":", 1)[1]
        names = algorithm_names()
        if algorithm not in names:
            close = difflib.get_close_matches(algorithm, names, n=1)
            hint = f"; did you mean nlopt:{close[0]}?" if close else ""
            raise ValueError(f"unknown nlopt algorithm {algorithm!r}{hint}")
        return NloptSolver(algorithm)
    close = difflib.get_close_matches(method, [*SOLVERS, "nlopt:LD_SLSQP"], n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise ValueError(f"unknown method {method!r}{hint} (known: {', '.join(method_names())})")


def solve(
    problem: Problem, method: str = "newton", state: State = None, **options: Any
) -> SolveResult:
    """Minimize a problem's energy (subject to its hard constraints) from ``state``.

    Returns a ``SolveResult`` whose fields are the same for every method.
    """
    solver = get_solver(method)
    options["max_seconds"] = time_limit(method, options.get("max_seconds"))
    if isinstance(solver, NloptSolver):
        return solver.solve(problem, state, **options)
    return run(solver, problem, state, **options)
