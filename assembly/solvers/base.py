"""The solver protocol, the shared stopping test and the shared line search.

A solver (``protocols.Solver``) has ``init_state(problem, state, options) -> Iterate``
and ``update(problem, iterate, options) -> Iterate``; ``run`` drives any of them with
one stopping test, one history and one callback. Problems are least-squares problems
with a retraction (``protocols.Problem``): ``initial_state()``, ``size``,
``evaluate(state) -> (r, J)``, ``residual(state) -> r`` (the values alone, for trial
steps), ``retract(state, delta)``, ``variable_scale()``, ``instance_residuals(state)``,
and for hard constraints ``has_hard`` and ``constraints(state)``
(``protocols.ConstrainedProblem``). A problem with bounds on some unknowns
(``protocols.BoundedProblem``) also has ``project_gradient(state, g)`` (the gradient
less what points out of them, which every stopping test reads), ``at_bounds(state,
direction)`` and ``bound_constraints(state)``.
"""

import time
from dataclasses import dataclass, field, replace
from typing import Any, cast

import numpy as np
import scipy.sparse as sp

from assembly.core.state import Constraints
from assembly.core.status import time_limit_message
from assembly.solvers.escape import escape
from assembly.solvers.protocols import ConstrainedProblem, Options, Problem, Solver, State
from assembly.solvers.result import Iteration, SolveResult, Termination
from energies.tolerances import (
    ARMIJO,
    CONSTRAINT_TOLERANCE,
    DEFAULT_TOLERANCE,
    FUNCTION_TOLERANCE,
    GRADIENT_TOLERANCE,
    STATIONARY_TOLERANCE,
    STEP_TOLERANCE,
)

DEFAULTS: Options = {
    "tolerance": DEFAULT_TOLERANCE,
    "max_iterations": 200,
    "gradient_tolerance": GRADIENT_TOLERANCE,
    "function_tolerance": FUNCTION_TOLERANCE,
    "step_tolerance": STEP_TOLERANCE,
    "constraint_tolerance": CONSTRAINT_TOLERANCE,
    "stationary_tolerance": STATIONARY_TOLERANCE,
    "max_escapes": 4,
    "max_seconds": None,
    "callback": None,
}


class Stop(Exception):  # noqa: N818
    """Raised by an update that can make no more progress."""

    def __init__(self, termination: Termination, message: str) -> None:
        super().__init__(message)
        self.termination = termination
        self.message = message


@dataclass
class Iterate:
    """The solver's view of one state; methods keep what else they need in ``memory``.

    ``gradient`` is that of the soft energy, or for methods with multipliers that of
    the Lagrangian at the latest multipliers; ``memory["constraints"]`` holds the hard
    constraints at ``state`` where the problem has any.
    """

    state: State
    residual: np.ndarray
    jacobian: sp.csr_matrix
    energy: float
    gradient: np.ndarray
    violation: float = 0.0
    step: float = 0.0
    memory: dict[str, Any] = field(default_factory=dict)


class Counted:
    """A problem whose evaluations are counted: one per state whose residual is computed."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        self.evaluations = 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.problem, name)

    def evaluate(self, state: State) -> tuple[np.ndarray, sp.csr_matrix]:
        """The problem's ``(r, J)``, counted."""
        self.evaluations += 1
        return self.problem.evaluate(state)

    def residual(self, state: State) -> np.ndarray:
        """The problem's residual ``r (N,)``, counted."""
        self.evaluations += 1
        return self.problem.residual(state)

    def energy(self, state: State) -> float:
        """``|r|^2`` at ``state``, counted."""
        residual = self.residual(state)
        return float(residual @ residual)

    def iterate(self, state: State, counted: bool = False, **memory: Any) -> Iterate:
        """An ``Iterate`` at ``state``: residual, Jacobian, energy and gradient.

        ``counted``: the residual at ``state`` was already counted (a trial step that is
        now accepted), so that only its Jacobian is new.
        """
        residual, jacobian = self.problem.evaluate(state)
        self.evaluations += not counted
        gradient = 2.0 * (jacobian.T @ residual)
        if hasattr(self.problem, "project_gradient"):
            gradient = self.problem.project_gradient(state, gradient)
        violation = 0.0
        if getattr(self.problem, "has_hard", False):
            memory["constraints"] = cast(ConstrainedProblem, self.problem).constraints(state)
            violation = constraint_violation(memory["constraints"])
        return Iterate(
            state,
            residual,
            jacobian,
            float(residual @ residual),
            gradient,
            violation,
            memory=memory,
        )


def constraint_violation(constraints: Constraints) -> float:
    """Largest violation ``max(|c_eq|, max(0, -c_ineq))`` of hard constraints."""
    parts = [np.abs(constraints.equality), np.maximum(0.0, -constraints.inequality)]
    return float(max((p.max() for p in parts if p.size), default=0.0))


def options_with_defaults(options: Options, extra: Options) -> Options:
    """The shared options merged with a method's own; unknown names are refused."""
    merged = {**DEFAULTS, **extra}
    unknown = sorted(set(options) - set(merged))
    if unknown:
        raise ValueError(
            f"unknown option(s) {', '.join(unknown)}; known: {', '.join(sorted(merged))}"
        )
    merged.update(options)
    return merged


def scaled_gradient_norm(problem: Problem, gradient: np.ndarray) -> float:
    """``|scale g|``: the gradient's norm in the units of ``variable_scale``."""
    return float(np.linalg.norm(problem.variable_scale() * gradient))


def stopping_test(
    problem: Problem,
    iterate: Iterate,
    iterations: int,
    options: Options,
    previous: float | None = None,
) -> tuple[Termination, str] | None:
    """The reason to stop at this iterate, or ``None`` to go on.

    The shared rule of every method: converged when the energy is below ``tolerance``
    with the hard constraints within ``constraint_tolerance``; stationary when the
    scaled gradient is below ``gradient_tolerance * max(1, E)``; a step below
    ``step_tolerance`` (scaled), or, with the hard constraints met, an energy that fell
    from ``previous`` (the last iterate's) by less than ``function_tolerance`` of
    itself, is a stall, judged by ``stalled``.
    """
    satisfied = iterate.violation <= options["constraint_tolerance"]
    if iterate.energy <= options["tolerance"] and satisfied:
        return Termination.CONVERGED, "energy below the tolerance"
    if iterations >= options["max_iterations"]:
        return Termination.MAX_ITERATIONS, f"stopped after {iterations} iterations"
    gradient = scaled_gradient_norm(problem, iterate.gradient)
    if gradient <= options["gradient_tolerance"] * max(1.0, iterate.energy) and satisfied:
        return Termination.STATIONARY, "gradient vanishes with energy left"
    if iterations and iterate.step <= options["step_tolerance"]:
        return stalled(
            problem,
            iterate,
            Termination.SMALL_STEP,
            f"step {iterate.step:.1e} below the step tolerance",
            options,
        )
    if (
        satisfied
        and previous is not None
        and 0.0 <= previous - iterate.energy <= options["function_tolerance"] * iterate.energy
    ):
        return stalled(
            problem,
            iterate,
            Termination.SMALL_STEP,
            f"the energy fell by less than {options['function_tolerance']:.0e} of itself",
            options,
        )
    return None


def stalled(
    problem: Problem, iterate: Iterate, termination: Termination, message: str, options: Options
) -> tuple[Termination, str]:
    """How a run that can make no more progress ended, the same for every method.

    Converged when the energy is below the tolerance; stationary (a conflict) when
    the constraints are satisfied and the scaled gradient is below
    ``stationary_tolerance * max(1, E)``; otherwise ``termination``.
    """
    satisfied = iterate.violation <= options["constraint_tolerance"]
    if iterate.energy <= options["tolerance"] and satisfied:
        return Termination.CONVERGED, "energy below the tolerance"
    gradient = scaled_gradient_norm(problem, iterate.gradient)
    if satisfied and gradient <= options["stationary_tolerance"] * max(1.0, iterate.energy):
        return Termination.STATIONARY, f"{message}; gradient {gradient:.1e} with energy left"
    return termination, message


LEAVABLE = (Termination.STATIONARY, Termination.SMALL_STEP)


def past_time_limit(options: Options) -> tuple[Termination, str]:
    """The stop of a run that reached ``max_seconds``."""
    return Termination.TIME_LIMIT, time_limit_message(options["max_seconds"])


def run(solver: Solver, problem: Problem, state: State = None, **options: Any) -> SolveResult:
    """Minimize with ``solver`` from ``state`` (the problem's start by default).

    Where the run would end stationary or stalled with energy left, ``escape`` looks
    for a lower state nearby (at most ``max_escapes`` times); the move counts as an
    iteration and the method starts afresh from there.
    """
    options = options_with_defaults(options, solver.options)
    if getattr(problem, "has_hard", False) and not solver.takes_hard:
        raise ValueError(
            f"method {solver.name!r} cannot take hard constraints; use 'sqp' or an nlopt "
            "algorithm that takes them (nlopt:LD_SLSQP, nlopt:LD_AUGLAG, nlopt:LN_COBYLA)"
        )
    counted = Counted(problem)
    start = time.perf_counter()
    iterate = solver.init_state(
        counted, problem.initial_state() if state is None else state, options
    )
    initial_energy = iterate.energy
    history = [record(counted, iterate)]
    rng = np.random.default_rng(0)
    escapes, iterations = 0, 0
    callback = options["callback"]
    deadline = None if options["max_seconds"] is None else start + options["max_seconds"]
    previous = None
    while True:
        reason = stopping_test(counted, iterate, iterations, options, previous)
        if reason is None and deadline is not None and time.perf_counter() >= deadline:
            reason = past_time_limit(options)
        if reason is None:
            previous = iterate.energy
            try:
                iterate = solver.update(counted, iterate, options)
            except Stop as stop:
                reason = stalled(counted, iterate, stop.termination, stop.message, options)
        if reason is not None:
            moved = None
            if reason[0] in LEAVABLE and escapes < options["max_escapes"]:
                moved = escape(counted, iterate.state, rng)
            if moved is None:
                termination, message = reason
                break
            escapes += 1
            previous = None
            iterate = solver.init_state(counted, moved[0], options)
            iterate.step = moved[1]
        iterations += 1
        history.append(record(counted, iterate))
        if callback is not None and callback(history[-1]):
            termination, message = Termination.STOPPED, "the callback asked to stop"
            break
    if escapes:
        message += f" (left {escapes} stationary start{'s' if escapes > 1 else ''})"
    return finish(
        solver.name,
        counted,
        iterate,
        initial_energy,
        termination,
        message,
        iterations,
        start,
        history,
    )


def record(problem: Problem, iterate: Iterate) -> Iteration:
    """The history's ``Iteration`` of an iterate."""
    return Iteration(
        iterate.energy,
        scaled_gradient_norm(problem, iterate.gradient),
        iterate.step,
        iterate.violation,
        iterate.state,
    )


def finish(
    method: str,
    problem: Counted,
    iterate: Iterate,
    initial_energy: float,
    termination: Termination,
    message: str,
    iterations: int,
    start: float,
    history: list[Iteration],
) -> SolveResult:
    """The ``SolveResult`` of a run that ended at ``iterate``."""
    poses = problem.poses(iterate.state) if hasattr(problem.problem, "poses") else None
    return SolveResult(
        method=method,
        termination=termination,
        message=message,
        state=iterate.state,
        poses=poses,
        initial_energy=initial_energy,
        energy=iterate.energy,
        violation=iterate.violation,
        residuals=problem.instance_residuals(iterate.state),
        iterations=iterations,
        evaluations=problem.evaluations,
        seconds=time.perf_counter() - start,
        history=history,
    )


def armijo(
    problem: Counted,
    iterate: Iterate,
    direction: np.ndarray,
    initial_step: float,
    shrink: float = 0.5,
    c1: float = ARMIJO,
    max_trials: int = 50,
) -> tuple[Iterate, float]:
    """Backtracking line search: the first ``a = initial_step shrink^k`` with sufficient decrease.

    ``direction (n,)`` is a descent direction in increment coordinates. Returns the new
    ``Iterate`` (its ``step`` the scaled length of the accepted step) and the step ``a``.
    """
    slope = float(iterate.gradient @ direction)
    if not slope < 0:
        raise Stop(Termination.SMALL_STEP, "no descent direction")
    scale = problem.variable_scale()
    step = initial_step
    for _ in range(max_trials):
        state = problem.retract(iterate.state, step * direction)
        if problem.energy(state) <= iterate.energy + c1 * step * slope:
            candidate = problem.iterate(state, counted=True)
            return replace(candidate, step=float(np.linalg.norm(step * direction / scale))), step
        step *= shrink
    raise Stop(Termination.SMALL_STEP, "the line search found no decrease")


def model_step(iterate: Iterate, direction: np.ndarray) -> float:
    """Step along ``direction`` that minimizes the Gauss-Newton model ``|r + a J d|^2``."""
    jd = iterate.jacobian @ direction
    curvature = float(jd @ jd)
    slope = float(iterate.gradient @ direction)
    return -slope / (2.0 * curvature) if curvature > 0 else 1.0
