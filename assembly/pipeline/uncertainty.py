"""How well a route hung on fitted parts is known: the 95% half-width of each free
length and angle, from the fitted poses' covariance.

The fitted parts are fixed in the solve. At its continuous solution ``x`` the
constraints' rows ``r(x, p)`` (every term's, soft and hard, unweighted:
``Problem.rows``) depend on the fitted poses ``p`` too, and to first order a change
``dp`` moves the solution by ``dx = -J_x^+ J_p dp`` (``J_x``, ``J_p``: their Jacobians
in the unknowns and in the fitted poses' increments: translation, then rotation, world
frame, ``Problem.retract``'s convention, as a fit's covariance is given). Where the
constraints leave the parameters a family, the member taken is the one nearest the
starts (``assembly.piping.members.nearest_member``), so ``dx`` is, along the family,
the change with the least change of the pull (``Anchored``); the family's curvature is
left out. The solution's covariance is then ``S C S^T`` with ``S = dx/dp`` and ``C``
the fits' covariances (block diagonal: the scans' noise is independent between fits).
A rounded parameter's ``S`` is that of the continuous solve; every other one's that of
the last solve, with the rounded ones held at their cuts, as the cut list gives it. An
angle held at a preferred value is exact (``0``).
"""

import copy
from dataclasses import replace
from typing import cast

import numpy as np
import scipy.linalg

from assembly.core.anchored import Anchored
from assembly.core.problem import Problem
from assembly.core.state import State
from assembly.fitting.precision import NORMAL_95
from assembly.piping.members import ANCHOR_WEIGHT, whole_svd
from assembly.piping.rounding import Rounding
from assembly.spec.building import build_problem
from assembly.spec.reading import Spec
from energies.rotations import POSE_SIZE
from energies.tolerances import NULL_RANK


def half_widths(spec: Spec, rounding: Rounding) -> dict[str, float]:
    """``{parameter name: 95% half-width}`` of every free parameter of the spec's
    problem (``rounding.original``), in the parameter's spec unit (mm, degrees), where
    the spec has fits into scans; ``{}`` where it has none (``cut_sensitivities``)."""
    if not spec.fits:
        return {}
    names, sensitivity = cut_sensitivities(spec, rounding, [fit.part for fit in spec.fits])
    covariance = scipy.linalg.block_diag(*(fit.made.covariance for fit in spec.fits))
    spread = np.einsum("ij,jk,ik->i", sensitivity, covariance, sensitivity)
    return dict(zip(names, (NORMAL_95 * np.sqrt(np.clip(spread, 0.0, None))).tolist(), strict=True))


def cut_sensitivities(
    spec: Spec, rounding: Rounding, fitted: list[int]
) -> tuple[list[str], np.ndarray]:
    """``sensitivities`` of the values a cut list gives: a rounded parameter's of the
    continuous solve (how far the ideal length is from what was computed); every other
    one's of the last solve, the rounded ones held at their cuts (what the others must
    be, those pieces cut)."""
    original, freed = rounding.original, freed_problem(spec, fitted)
    names, continuous = sensitivities(
        original, freed, rounding.member.problem, cast(State, rounding.continuous.state), fitted
    )
    _, last = sensitivities(
        original, freed, rounding.problem, cast(State, rounding.result.state), fitted
    )
    rounded = np.isin(np.flatnonzero(original.parameter_free), rounding.rounded)
    return names, np.where(rounded[:, None], continuous, last)


def freed_problem(spec: Spec, fitted: list[int]) -> Problem:
    """The spec's problem with the parts ``fitted`` (indices among its parts) free: its
    Jacobian has their pose columns."""
    freed = copy.copy(spec)
    freed.parts = [
        replace(part, fixed=False) if i in fitted else part for i, part in enumerate(spec.parts)
    ]
    return build_problem(freed)[0]


def sensitivities(
    original: Problem, freed: Problem, problem: Problem, state: State, fitted: list[int]
) -> tuple[list[str], np.ndarray]:
    """The names of the free parameters of ``original`` (the spec's problem) and
    ``(k, 6 F)``: each one's change (mm, degrees) per unit change of the poses of the
    parts ``fitted`` (indices among the spec's parts; translation in mm, rotation in
    radians, world frame, as ``Problem.retract`` moves a part) at the solution ``state``
    of ``problem`` (``original`` with some parameters held: a row is zero where it holds
    its parameter); ``freed`` is ``original`` with the fitted parts free
    (``freed_problem``)."""
    freed = freed.with_parameters(state.parameters, ~problem.parameter_free)
    columns = (freed.pose_column[fitted][:, None] + np.arange(POSE_SIZE)).ravel()
    by_fitted = freed.rows(state)[1][:, columns].toarray()
    scale = problem.variable_scale()
    turned, values, right = whole_svd(problem.rows(state)[1].toarray() * scale, by_fitted)
    rank = int(np.count_nonzero(values > NULL_RANK * values.max(initial=0.0)))
    change = -right[:rank].T @ (cast(np.ndarray, turned)[:rank] / values[:rank, None])
    null = scale[:, None] * right[rank:].T
    pull = Anchored(problem, ANCHOR_WEIGHT).pull.toarray()
    if null.shape[1] and pull.shape[0]:
        along, *_ = np.linalg.lstsq(pull @ null, -(pull @ (scale[:, None] * change)), rcond=None)
        change = change + right[rank:].T @ along
    change = scale[:, None] * change
    free = np.flatnonzero(original.parameter_free)
    out = np.zeros((len(free), len(columns)))
    for row, k in enumerate(free):
        column = problem.parameter_column[k]
        if column >= 0:
            out[row] = change[column] * original.parameters[k].shown(1.0)
    return [original.parameter_name(k) for k in free], out
