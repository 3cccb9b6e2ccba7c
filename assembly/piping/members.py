"""The continuous solve of a problem with free parameters, and the member of a family
it takes.

Where the constraints leave the free parameters a family of solutions (two elbow
angles that trade against the travel and the field-fit length, say), which member a
solve reaches would depend on where it starts. So the solve is made in two steps: first
with the parameters pulled toward their starts (``assembly.core.anchored``), then
exactly from there, which lands on the member near the one nearest the starts (each
parameter's distance measured across its range), whatever the parts' start poses.

The family is then named: the free parameters that the freedom analysis at the
continuous solution finds free. Where some of them are angles with ``prefer`` values,
the members with those angles at preferred values are tried, the nearest to the
continuous solution first (within the bounds); the first that closes is taken, with
the preferred angles held. Where none closes, the continuous member is kept.
"""

import heapq
import itertools
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from assembly.core.analysis import diagnose
from assembly.core.anchored import Anchored
from assembly.core.elimination import NotFactored
from assembly.core.problem import Problem
from assembly.solvers import SolveResult, Termination
from energies.tolerances import ANCHOR_FUNCTION_TOLERANCE, NEAREST_STEP_TOLERANCE, NULL_RANK

ANCHOR_WEIGHT = 1.0  # length units: the energy of moving a parameter across its range
MAX_PREFERRED_TRIALS = 16  # members with preferred angles tried, nearest first
NEAREST_PER_ANGLE = 3  # an angle's preferred values combined, nearest the solution first
NEAREST_STEPS = 20  # steps along a family toward the member nearest the starts, at most

Solve = Callable[..., SolveResult]  # (problem, state=None) -> SolveResult


@dataclass
class Member:
    """The continuous solve's outcome.

    ``problem`` is the problem to round (the preferred angles held in it), ``result``
    its continuous solution; ``solves`` every solve made, in order. ``family`` names
    the free parameters that trade against each other at the continuous solution
    (empty where the constraints fix them); ``preferred`` the angles held at preferred
    values (``{name: degrees}``, empty where none was taken); ``tried`` the preferred
    combinations tried that did not close (``[{name: degrees}]``).
    """

    problem: Problem
    result: SolveResult
    solves: list[SolveResult]
    family: list[str] = field(default_factory=list)
    preferred: dict[str, float] = field(default_factory=dict)
    tried: list[dict[str, float]] = field(default_factory=list)


def _closes(result: SolveResult, limit: float) -> bool:
    return result.termination is Termination.CONVERGED and all(
        float(r.max(initial=0.0)) <= limit for r in result.residuals
    )


def family_of(problem: Problem, result: SolveResult, tolerance: float) -> list[str]:
    """The free parameters left free at a solution (``diagnose``), or ``[]`` where its
    Jacobian cannot be factored."""
    try:
        return diagnose(problem, result.state, tolerance).parameters
    except NotFactored:
        return []


def _family_indices(problem: Problem, family: list[str]) -> list[int]:
    """The parameter indices of a family's names."""
    names = {problem.parameter_name(k): int(k) for k in np.flatnonzero(problem.parameter_free)}
    return [names[name] for name in family]


def _candidates(problem: Problem, family: list[str], values: np.ndarray):
    """``(indices, combinations)``: the family's angles with preferred values within
    their bounds, and their combinations nearest ``values`` first (radians)."""
    indices, choices = [], []
    for k in _family_indices(problem, family):
        parameter = problem.parameters[k]
        inside = [v for v in parameter.prefer if parameter.lower <= v <= parameter.upper]
        if inside:
            indices.append(k)
            choices.append(
                sorted(inside, key=lambda v, k=k: abs(v - values[k]))[:NEAREST_PER_ANGLE]
            )
    if not indices:
        return indices, []
    combinations = heapq.nsmallest(
        MAX_PREFERRED_TRIALS,
        itertools.product(*choices),
        key=lambda c: float(np.abs(np.subtract(c, values[indices])).sum()),
    )
    return indices, combinations


def whole_svd(
    matrix: np.ndarray, right_hand: np.ndarray | None = None
) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
    """``(left^T right_hand, values, right)`` of the SVD of ``matrix (m, n)`` with
    ``right (n, n)`` whole (the null directions its last rows) for any ``m``: a tall
    matrix is first reduced to its ``(n, n)`` triangle, so nothing of ``m x m`` is made.
    ``right_hand (m, k)``, where given, comes out in the left singular vectors' basis
    (``(min(m, n), k)``; ``None`` where none is given)."""
    if matrix.shape[0] > matrix.shape[1]:
        orthogonal, matrix = np.linalg.qr(matrix)
        right_hand = None if right_hand is None else orthogonal.T @ right_hand
    left, values, right = np.linalg.svd(matrix)
    return (None if right_hand is None else left.T @ right_hand), values, right


def nearest_member(
    problem: Problem, result: SolveResult, solve: Solve, limit: float
) -> list[SolveResult]:
    """The solves that walk to the member of a family nearest the starts, from
    ``result`` (a member that closes), the last of them there (none where ``result``
    is):
    steps along the family (the null directions of the Jacobian of every term's rows,
    soft and hard, unknowns in their typical sizes) that take the pull (``Anchored``) to
    its least there, each closed again by an exact solve (within ``limit``, as
    ``solve_member`` judges it), until a step moves no unknown by more than
    ``NEAREST_STEP_TOLERANCE`` of its size (``NEAREST_STEPS`` at most). The pulled solve
    alone stops where the pull is flat along the family, which would leave the member to
    the start; this takes it to the one the starts name."""
    anchored = Anchored(problem, ANCHOR_WEIGHT)
    scale = problem.variable_scale()
    solves: list[SolveResult] = []
    for _ in range(NEAREST_STEPS):
        state = result.state
        _, values, right = whole_svd(problem.rows(state)[1].toarray() * scale)
        rank = int(np.count_nonzero(values > NULL_RANK * values.max(initial=0.0)))
        null = right[rank:].T
        if not null.shape[1]:
            break
        along, *_ = np.linalg.lstsq(
            anchored.pull.toarray() @ (scale[:, None] * null),
            -anchored.pull_rows(state),
            rcond=None,
        )
        step = null @ along
        if np.abs(step).max(initial=0.0) <= NEAREST_STEP_TOLERANCE:
            break
        closed = solve(problem, state=problem.retract(state, scale * step))
        if not _closes(closed, limit):
            break
        solves.append(closed)
        result = closed
    return solves


def solve_member(problem: Problem, solve: Solve, limit: float, tolerance: float) -> Member:
    """The continuous solve of ``problem`` (see the module): ``solve(problem, state=...)``
    makes one solve, ``limit`` is the residual under which a constraint holds and
    ``tolerance`` the energy tolerance of the freedom analysis."""
    if not problem.parameter_free.any():
        result = solve(problem)
        return Member(problem, result, [result])
    pulled = solve(Anchored(problem, ANCHOR_WEIGHT), function_tolerance=ANCHOR_FUNCTION_TOLERANCE)
    result = solve(problem, state=pulled.state)
    member = Member(problem, result, [pulled, result])
    if result.termination is Termination.TIME_LIMIT or not _closes(result, limit):
        return member
    member.family = family_of(problem, result, tolerance)
    walked = nearest_member(problem, result, solve, limit) if member.family else []
    if walked:
        member.solves += walked
        member.result = result = walked[-1]
    indices, combinations = _candidates(problem, member.family, result.state.parameters)
    for combination in combinations:
        values = result.state.parameters.copy()
        values[indices] = combination
        fixed = np.zeros(values.size, dtype=bool)
        fixed[indices] = True
        held = problem.with_parameters(values, fixed)
        trial = solve(held, state=replace(result.state, parameters=values))
        member.solves.append(trial)
        shown = {
            problem.parameter_name(k): problem.parameters[k].shown(v)
            for k, v in zip(indices, combination, strict=True)
        }
        if _closes(trial, limit):
            walked = nearest_member(held, trial, solve, limit)
            member.solves += walked
            member.problem, member.preferred = held, shown
            member.result = walked[-1] if walked else trial
            return member
        member.tried.append(shown)
        if trial.termination is Termination.TIME_LIMIT:
            break
    return member
