"""Solving with free parameters: continuous, then rounded to the fitter's step.

The assembly is solved with every free parameter continuous, and where the constraints
leave the parameters a family of solutions, one member of it is taken
(``assembly.piping.members``: near the starts, or with angles at preferred values).
Then every free parameter that has a ``step`` and is not on a ``field_fit`` part is
rounded to the nearest multiple of its step within its bounds and fixed there, and the
assembly is solved again from the continuous solution, the field-fit parts taking up
the remainder. The misfit is what the joints miss by after that: the largest distance
(length units) and the largest angle (radians) of any constraint. Within the
``Fabrication`` tolerances the route closes; beyond them, each rounded parameter is
freed alone in turn, and the one whose freeing closes it is named.
"""

import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from assembly.core.part import Part
from assembly.core.problem import Problem
from assembly.core.state import State
from assembly.piping.fabrication import Fabrication, Misfit, misfit_of
from assembly.piping.generated import solved
from assembly.piping.members import Member, solve_member
from assembly.solvers import SolveResult, Termination, solve, time_limit
from assembly.solvers.base import past_time_limit
from energies.tolerances import DEFAULT_TOLERANCE, LEAST_SECONDS


@dataclass
class Rounding:
    """The outcome of ``solve_rounded``.

    ``problem`` and ``result`` are those of the last solve (the rounded parameters fixed
    in it); ``original`` the problem as given and ``continuous`` its result with every
    free parameter continuous; ``member`` the continuous solve's family and preferred
    angles; ``rounded`` the indices of the parameters rounded; ``misfit`` what the
    rounded solve's joints miss by (``None`` where nothing was rounded), ``within``
    whether that is within the fabrication tolerances; ``free_to_close`` the name of
    the rounded parameter whose freeing alone closes a misfit beyond them (``None``
    where none does, or none is needed).
    """

    problem: Problem
    result: SolveResult
    original: Problem
    continuous: SolveResult
    member: Member
    rounded: list[int]
    misfit: Misfit | None = None
    within: bool = True
    free_to_close: str | None = None
    searched: bool = False  # the misfit was beyond the tolerances and the search ran

    @property
    def closes(self) -> bool | None:
        """Whether freeing one rounded parameter closes the misfit: ``None`` where no
        misfit is beyond the tolerances."""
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


def solve_rounded(
    problem: Problem, method: str, limit: float, fabrication: Fabrication, **options: Any
) -> Rounding:
    """Solve continuous, round, fix and solve again (see the module); a ``Rounding``.

    The result's counts (iterations, evaluations, seconds) are those of all the solves
    together, its history theirs one after the other. ``limit`` is the residual under
    which a constraint of the continuous solve holds, ``fabrication`` what a rounded
    route may miss by. ``max_seconds`` (default: that of the method,
    ``solvers.time_limit``) bounds all the solves together.
    """
    seconds = time_limit(method, options.pop("max_seconds", None))
    deadline = None if seconds is None else time.perf_counter() + seconds

    def timed(problem, **given):
        """A solve with the time left of the whole rounding."""
        if deadline is not None:
            given["max_seconds"] = max(deadline - time.perf_counter(), LEAST_SECONDS)
        return solve(problem, method, **{**options, **given})

    original = problem
    member = solve_member(problem, timed, limit, options.get("tolerance", DEFAULT_TOLERANCE))
    problem, continuous = member.problem, member.result
    targets = rounded_parameters(problem)
    if not targets or largest_residual(continuous) > limit:
        return Rounding(
            problem, totals(member.solves, continuous), original, continuous, member, []
        )
    values = continuous.state.parameters.copy()
    values[targets] = [problem.parameters[k].rounded(values[k]) for k in targets]
    fixed = np.zeros(values.size, dtype=bool)
    fixed[targets] = True
    start = replace(continuous.state, parameters=values)
    rounded_problem = problem.with_parameters(values, fixed)
    final = timed(rounded_problem, state=start)
    solves = [*member.solves, final]
    misfit = misfit_of(rounded_problem, final.state)
    within = misfit.within(fabrication)
    free_to_close, searched = None, False
    if not within:
        searched = True
        for k in targets:
            if deadline is not None and time.perf_counter() >= deadline:
                break
            alone = fixed.copy()
            alone[k] = False
            freed = problem.with_parameters(values, alone)
            trial = timed(freed, state=start)
            solves.append(trial)
            if misfit_of(freed, trial.state).within(fabrication):
                free_to_close = problem.parameter_name(k)
                break
    result = totals(solves, final)
    if result.termination is Termination.TIME_LIMIT:
        result = replace(result, message=past_time_limit({"max_seconds": seconds})[1])
    return Rounding(
        rounded_problem,
        result,
        original,
        continuous,
        member,
        targets,
        misfit,
        within,
        free_to_close,
        searched,
    )


def totals(solves: list[SolveResult], last: SolveResult) -> SolveResult:
    """``last`` with the counts (iterations, evaluations, seconds) of all ``solves``, the
    first one's initial energy and the history of them all."""
    return replace(
        last,
        initial_energy=solves[0].initial_energy,
        iterations=sum(s.iterations for s in solves),
        evaluations=sum(s.evaluations for s in solves),
        seconds=sum(s.seconds for s in solves),
        history=[record for s in solves for record in s.history],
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
