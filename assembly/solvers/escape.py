"""Leaving stationary points that are not minima.

A mate started exactly half a turn off, a parallel constraint started exactly
perpendicular, or a part whose translation has converged while its rotation sits at a
saddle has zero gradient with energy left; Gauss-Newton, first-order methods and
quasi-Newton methods alike stop there. Such a point has a direction of negative
curvature. ``escape`` finds one from the exact Hessian of the measure

    F(x) = E(x) + |c_eq(x)|^2 + |min(0, c_in(x))|^2

(the soft energy plus the squared violation of the hard constraints) on the unknowns
of the rows with the largest values, by central differences of the exact gradient
``2 [J; A]^T [r; c]`` through the retraction's chart, and takes the lowest point along
it. Random probes follow where the curvature shows no way down.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal, cast, overload

import numpy as np
import scipy.sparse as sp

from energies.tolerances import ESCAPE_DECREASE, NEGATIVE_CURVATURE

if TYPE_CHECKING:
    from assembly.solvers.protocols import ConstrainedProblem, Problem, State

SUBSPACE = 48  # unknowns whose Hessian is differenced: 2 * SUBSPACE gradient evaluations
DIFFERENCE = 1e-4  # scaled step of the central differences
STEPS = 2.0 ** -np.arange(-1, 12)  # scaled steps tried along a direction of negative curvature
PROBE = 1e-2  # scaled length of a random probe


@overload
def measure(
    problem: Problem, state: State, jacobian: Literal[True] = True
) -> tuple[np.ndarray, sp.csr_matrix]: ...


@overload
def measure(problem: Problem, state: State, jacobian: Literal[False]) -> np.ndarray: ...


def measure(
    problem: Problem, state: State, jacobian: bool = True
) -> np.ndarray | tuple[np.ndarray, sp.csr_matrix]:
    """``F``'s residual ``(N,)`` (and its Jacobian ``(N, n)`` CSR with ``jacobian``)."""
    if jacobian:
        values, matrix = problem.evaluate(state)
    else:
        values, matrix = problem.residual(state), None
    if not getattr(problem, "has_hard", False):
        return (values, matrix) if jacobian else values
    constraints = cast("ConstrainedProblem", problem).constraints(state, jacobian=jacobian)
    violated = constraints.inequality < 0
    values = np.concatenate(
        [values, constraints.equality, np.where(violated, constraints.inequality, 0.0)]
    )
    if not jacobian:
        return values
    inequality = sp.diags(violated.astype(float)) @ constraints.inequality_jacobian
    return values, sp.vstack([matrix, constraints.equality_jacobian, inequality], format="csr")


def escape(problem: Problem, state: State, rng: np.random.Generator) -> tuple[State, float] | None:
    """``(state, scaled step length)`` of lower ``F`` near a stationary ``state``, or ``None``."""
    if problem.size == 0:
        return None
    values, matrix = measure(problem, state)
    target = float(values @ values) * (1.0 - ESCAPE_DECREASE)
    scale = problem.variable_scale()
    columns = _columns_of_largest_rows(values, matrix)
    directions = _negative_curvature(problem, state, columns, scale)
    steps = [sign * step * d for d in directions for step in STEPS for sign in (1.0, -1.0)]
    found = _lowest(problem, state, steps, scale, target)
    if found is None:
        probes = rng.normal(size=(4 * max(1, min(problem.size, 16)), problem.size))
        probes *= PROBE / np.linalg.norm(probes, axis=1, keepdims=True)
        found = _lowest(problem, state, probes, scale, target)
    return found


def _lowest(problem, state, steps, scale, target):
    """The lowest ``retract(state, scale * step)`` with ``F`` below ``target``, and its step."""
    best = None
    for step in steps:
        candidate = problem.retract(state, scale * step)
        residual = measure(problem, candidate, jacobian=False)
        level = float(residual @ residual)
        if level < target:
            best, target = (candidate, float(np.linalg.norm(step))), level
    return best


def _columns_of_largest_rows(values, matrix, limit=SUBSPACE):
    """Up to ``limit`` unknowns, taken from the rows in order of decreasing ``|value|``."""
    matrix = sp.csr_matrix(matrix)
    order = np.argsort(-np.abs(values), kind="stable")
    order = order[np.abs(values[order]) > 0]
    chosen = []
    seen = set()
    for row in order:
        for column in matrix.indices[matrix.indptr[row] : matrix.indptr[row + 1]]:
            if column not in seen:
                seen.add(column)
                chosen.append(column)
        if len(chosen) >= limit:
            break
    return np.array(sorted(chosen[:limit]), dtype=np.int64)


def _chart_gradient(problem, state, delta):
    """``(n,)`` gradient of ``F`` in the chart ``delta -> retract(state, delta)``."""
    values, matrix = measure(problem, problem.retract(state, delta))
    return problem.retraction_jacobian(delta).T @ (2.0 * (matrix.T @ values))


def _negative_curvature(problem, state, columns, scale):
    """Unit ``(n,)`` directions (scaled) of negative curvature of ``F``, most negative first."""
    if columns.size == 0:
        return []
    hessian = np.empty((columns.size, columns.size))
    for k, column in enumerate(columns):
        delta = np.zeros(problem.size)
        delta[column] = DIFFERENCE * scale[column]
        forward = _chart_gradient(problem, state, delta)
        backward = _chart_gradient(problem, state, -delta)
        hessian[:, k] = (forward - backward)[columns] * scale[columns] / (2.0 * DIFFERENCE)
    eigenvalues, vectors = np.linalg.eigh(0.5 * (hessian + hessian.T))
    floor = -NEGATIVE_CURVATURE * max(1.0, float(np.abs(eigenvalues).max()))
    directions: list[np.ndarray] = []
    for value, vector in zip(eigenvalues, vectors.T, strict=True):
        if value < floor and len(directions) < 3:
            direction = np.zeros(problem.size)
            direction[columns] = vector
            directions.append(direction)
    return directions
