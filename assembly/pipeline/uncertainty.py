"""How well a route hung on fitted parts is known: the 95% half-width of each free
length and angle, from the fitted poses' covariance.

The fitted parts are fixed in the solve. At its continuous solution ``x`` the residual
``r(x, p)`` depends on the fitted poses ``p`` too, and to first order a change ``dp``
moves the solution by ``dx = -J_x^+ J_p dp`` (``J_x``, ``J_p``: the residual's Jacobians
in the unknowns and in the fitted poses' increments: translation, then rotation, world
frame, ``Problem.retract``'s convention, as a fit's covariance is given). Where the
constraints leave the parameters a family, the member taken is the one nearest the
starts (``assembly.piping.members.nearest_member``), so ``dx`` is, along the family,
the change with the least change of the pull (``Anchored``); the family's curvature is
left out. The solution's covariance is then ``S C S^T`` with ``S = dx/dp`` and ``C``
the fits' covariances (block diagonal: the scans' noise is independent between fits).
An angle held at a preferred value is exact (``0``).
"""

import copy
from dataclasses import replace
from typing import cast

import numpy as np
import scipy.linalg

from assembly.core.anchored import Anchored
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
    the spec has fits into scans; ``{}`` where it has none."""
    if not spec.fits:
        return {}
    names, sensitivity = sensitivities(spec, rounding, [fit.part for fit in spec.fits])
    covariance = scipy.linalg.block_diag(*(fit.made.covariance for fit in spec.fits))
    spread = np.einsum("ij,jk,ik->i", sensitivity, covariance, sensitivity)
    return dict(zip(names, (NORMAL_95 * np.sqrt(np.clip(spread, 0.0, None))).tolist(), strict=True))


def sensitivities(
    spec: Spec, rounding: Rounding, fitted: list[int]
) -> tuple[list[str], np.ndarray]:
    """The names of the free parameters of ``rounding.original`` and ``(k, 6 F)``: each
    one's change (mm, degrees) per unit change of the poses of the parts ``fitted``
    (indices among the spec's parts; translation in mm, rotation in radians, world
    frame, as ``Problem.retract`` moves a part), at the continuous solution."""
    held = rounding.member.problem
    state = cast(State, rounding.continuous.state)
    freed_spec = copy.copy(spec)
    freed_spec.parts = [
        replace(part, fixed=False) if i in fitted else part for i, part in enumerate(spec.parts)
    ]
    freed, _ = build_problem(freed_spec)
    freed = freed.with_parameters(state.parameters, ~held.parameter_free)
    columns = (freed.pose_column[fitted][:, None] + np.arange(POSE_SIZE)).ravel()
    by_fitted = freed.jacobian(state)[:, columns].toarray()
    scale = held.variable_scale()
    turned, values, right = whole_svd(held.jacobian(state).toarray() * scale, by_fitted)
    rank = int(np.count_nonzero(values > NULL_RANK * values.max(initial=0.0)))
    change = -right[:rank].T @ (cast(np.ndarray, turned)[:rank] / values[:rank, None])
    null = scale[:, None] * right[rank:].T
    pull = Anchored(held, ANCHOR_WEIGHT).pull.toarray()
    if null.shape[1] and pull.shape[0]:
        along, *_ = np.linalg.lstsq(pull @ null, -(pull @ (scale[:, None] * change)), rcond=None)
        change = change + right[rank:].T @ along
    change = scale[:, None] * change
    problem = rounding.original
    free = np.flatnonzero(problem.parameter_free)
    out = np.zeros((len(free), len(columns)))
    for row, k in enumerate(free):
        column = held.parameter_column[k]
        if column >= 0:
            out[row] = change[column] * problem.parameters[k].shown(1.0)
    return [problem.parameter_name(k) for k in free], out
