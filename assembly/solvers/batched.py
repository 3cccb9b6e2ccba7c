"""Levenberg-Marquardt on many independent single-pose problems at once.

``K`` poses, each with its own weighted least-squares problem over the same ``m``
residuals (the samples of a fit, placed by ``K`` candidate poses): every iteration is
one batched evaluation of the poses still moving and one 6x6 solve for each. Each pose
keeps its own damping (Marquardt's, on the diagonal of its normal matrix, floored at
``1e-12`` of its largest entry), accepts only a step that lowers its own weighted
energy (damping divided by 3; otherwise multiplied by 4), and stops once its step is
below ``step_tolerance``, in radians plus translation over ``length``: the step tried,
accepted or not, so that a pose also stops where no step longer than that lowers its
energy. Weights are
recomputed from the residuals after each accepted step (a robust loss reweights).
Increments follow ``energies.rotations``: ``R <- Exp(w) R``, ``t <- t + v``.
"""

import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from energies.rotations import exp
from energies.tolerances import DAMPING_FLOOR, DIAGONAL_FLOOR, INITIAL_DAMPING


class PosesResult(NamedTuple):
    """``rotations (K, 3, 3)``, ``translations (K, 3)``, ``values (K, m)`` at them, the
    path ``(iterations + 1, K, 4, 4)``, ``converged (K,)``: the pose stopped by the
    step rule (not by the iteration limit), and ``iterations (K,)``: the iterations each
    pose took before it stopped."""

    rotations: np.ndarray
    translations: np.ndarray
    values: np.ndarray
    path: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray


def solve_poses(
    evaluate: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
    weigh: Callable[[np.ndarray], np.ndarray],
    rotations: np.ndarray,
    translations: np.ndarray,
    iterations: int,
    length: float,
    step_tolerance: float,
    deadline: float | None = None,
) -> PosesResult:
    """Minimize ``sum_i w_ki r_ki^2`` for each pose ``k``.

    Parameters
    ----------
    evaluate : ``(rotations (k, 3, 3), translations (k, 3)) -> (values (k, m),
        jacobians (k, m, 6))`` of any ``k`` of the poses
    weigh : ``values (k, m) -> weights (k, m)``
    rotations, translations : ``(K, 3, 3)``, ``(K, 3)`` starting poses (not modified)
    iterations : the number of iterations (a pose that stops early stays where it is)
    length : the length that a translation is measured in for the step rule
    step_tolerance : the step below which a pose stops
    deadline : a ``time.perf_counter`` time past which no further iteration begins
    """
    rotations, translations = rotations.copy(), translations.copy()
    count = len(rotations)
    values, jacobians = evaluate(rotations, translations)
    weights = weigh(values)
    damping = np.full(count, INITIAL_DAMPING)
    moving = np.ones(count, dtype=bool)
    taken = np.zeros(count, dtype=np.int64)
    path = [_matrices(rotations, translations)]
    for _ in range(iterations):
        if deadline is not None and time.perf_counter() >= deadline:
            break
        index = np.flatnonzero(moving)
        if index.size == 0:
            path.append(path[-1])
            continue
        taken[index] += 1
        j, w, r = jacobians[index], weights[index], values[index]
        energy = np.sum(w * r**2, axis=1)
        normal = np.einsum("kmi,km,kmj->kij", j, w, j)
        gradient = np.einsum("kmi,km,km->ki", j, w, r)
        diagonal = np.maximum(
            np.einsum("kii->ki", normal), DIAGONAL_FLOOR * normal.max(axis=(1, 2))[:, None]
        )
        damped = normal + damping[index, None, None] * _diagonal_matrices(diagonal)
        step = -np.linalg.solve(damped, gradient[..., None])[..., 0]
        new_rotations = exp(step[:, 3:]) @ rotations[index]
        new_translations = translations[index] + step[:, :3]
        new_values, new_jacobians = evaluate(new_rotations, new_translations)
        better = np.sum(w * new_values**2, axis=1) < energy
        kept = index[better]
        rotations[kept], translations[kept] = new_rotations[better], new_translations[better]
        values[kept], jacobians[kept] = new_values[better], new_jacobians[better]
        damping[index] = np.where(
            better, np.maximum(damping[index] / 3.0, DAMPING_FLOOR), damping[index] * 4.0
        )
        size = np.linalg.norm(step[:, 3:], axis=1) + np.linalg.norm(step[:, :3], axis=1) / length
        moving[index] = size > step_tolerance
        weights[kept] = weigh(values[kept])
        path.append(_matrices(rotations, translations))
    return PosesResult(rotations, translations, values, np.array(path), ~moving, taken)


def _diagonal_matrices(rows):
    out = np.zeros(rows.shape + (rows.shape[-1],))
    index = np.arange(rows.shape[-1])
    out[..., index, index] = rows
    return out


def _matrices(rotations, translations):
    out = np.tile(np.eye(4), (len(rotations), 1, 1))
    out[:, :3, :3], out[:, :3, 3] = rotations, translations
    return out
