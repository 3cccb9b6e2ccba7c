"""Solving with free parameters: continuous, then rounded to the fitter's step.

The assembly is solved with every free parameter continuous. Then every free parameter
that has a ``step`` and is not on a ``field_fit`` part is rounded to the nearest
multiple of its step within its bounds and fixed there, and the assembly is solved
again from the continuous solution, the field-fit parts taking up the remainder. The
misfit is the largest constraint residual that the rounded solve leaves; where it is
above the limit, each rounded parameter is freed alone in turn, and the one whose
freeing leaves the least misfit is named where that misfit is within the limit.
"""

import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from assembly.core.part import Part
from assembly.core.problem import Problem
from assembly.core.state import State
from assembly.piping.generated import solved
from assembly.solvers import SolveResult, Termination, solve, time_limit
from assembly.solvers.base import past_time_limit
from energies.tolerances import LEAST_SECONDS


@dataclass
class Rounding:
    """The outcome of ``solve_rounded``.

    ``problem`` and ``result`` are those of the last solve (the rounded parameters fixed
    in it); ``original`` the problem as given and ``continuous`` its result with every
    free parameter continuous; ``rounded`` the indices of the parameters rounded;
    ``misfit`` the largest constraint residual
    after rounding (``None`` where nothing was rounded); ``free_to_close`` the name of
    the rounded parameter whose freeing alone closes a misfit above the limit (``None``
    where none does, or none is needed).
    """

    problem: Problem
    result: SolveResult
    original: Problem
    continuous: SolveResult
    rounded: list[int]
    misfit: float | None = None
    free_to_close: str | None = None
    searched: bool = False  # the misfit was above the limit and the search ran

    @property
    def closes(self) -> bool | None:
        """Whether freeing one rounded parameter closes the misfit: ``None`` where no
        misfit is above the limit."""
        if self.free_to_close is not None:
            return True
        return False if self.searched else None


def largest_residual(result: SolveResult) -> float:
    """The largest instance residual of a result (length units), 0 where there is none."""
    return max((float(r.max()) for r in result.residuals if r.size), default=0.0)


def rounded_parameters(problem: Problem) -> list[int]:
    """Indices of the free parameters that are rounded: those with a step, off field-fit parts."""
    return [
        int(k)
        for k in np.flatnonzero(problem.parameter_free)
        if problem.parameters[k].step is not None
        and not problem.parts[problem.parameter_part[k]].shape.field_fit
    ]


def solve_rounded(problem: Problem, method: str, limit: float, **options: Any) -> Rounding:
    """Solve continuous, round, fix and solve again (see the module); a ``Rounding``.

    The result's counts (iterations, evaluations, seconds) are those of all the solves
    together, its history that of the continuous and the rounded solve. ``limit`` is
    the residual under which a constraint holds. ``max_seconds`` (default: that of the
    method, ``solvers.time_limit``) bounds all the solves together.
    """
    seconds = time_limit(method, options.pop("max_seconds", None))
    deadline = None if seconds is None else time.perf_counter() + seconds

    def timed(problem, **given):
        """A solve with the time left of the whole rounding."""
        if deadline is not None:
            given["max_seconds"] = max(deadline - time.perf_counter(), LEAST_SECONDS)
        return solve(problem, method, **given, **options)

    continuous = timed(problem)
    targets = rounded_parameters(problem)
    if not targets or largest_residual(continuous) > limit:
        return Rounding(problem, continuous, problem, continuous, [])
    values = continuous.state.parameters.copy()
    values[targets] = [problem.parameters[k].rounded(values[k]) for k in targets]
    fixed = np.zeros(values.size, dtype=bool)
    fixed[targets] = True
    start = replace(continuous.state, parameters=values)
    rounded_problem = problem.with_parameters(values, fixed)
    final = timed(rounded_problem, state=start)
    solves = [continuous, final]
    misfit = largest_residual(final)
    free_to_close, trials = None, []
    if misfit > limit:
        for k in targets:
            if deadline is not None and time.perf_counter() >= deadline:
                break
            alone = fixed.copy()
            alone[k] = False
            trial = timed(problem.with_parameters(values, alone), state=start)
            solves.append(trial)
            trials.append((largest_residual(trial), k))
        least, best = min(trials, default=(np.inf, None))
        if least <= limit:
            free_to_close = problem.parameter_name(best)
    result = replace(
        final,
        initial_energy=continuous.initial_energy,
        iterations=sum(s.iterations for s in solves),
        evaluations=sum(s.evaluations for s in solves),
        seconds=sum(s.seconds for s in solves),
        history=continuous.history + final.history,
    )
    if result.termination is Termination.TIME_LIMIT:
        result = replace(result, message=past_time_limit({"max_seconds": seconds})[1])
    return Rounding(
        rounded_problem, result, problem, continuous, targets, misfit, free_to_close, bool(trials)
    )


def solved_parts(problem: Problem, state: State, continuous: State) -> list[Part]:
    """The problem's parts, those with shapes made again at the parameters of ``state``
    (the ``continuous`` state's before rounding)."""
    out = []
    for i, part in enumerate(problem.parts):
        if part.shape is None:
            out.append(part)
            continue
        mine = problem.parameter_part == i
        out.append(solved(part, state.parameters[mine], continuous.parameters[mine]))
    return out
