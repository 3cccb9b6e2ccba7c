"""Polishing many poses of a part on a target at once: the fit energy, its robust
weights, and Levenberg-Marquardt vectorized over the poses (``solve_poses``).

The residual of a sample is the target's signed distance at ``x = R p + t``, its
Jacobian ``[g, (R p) x g]`` by the increment convention of ``energies.rotations``.
Outliers are handled by iteratively reweighted least squares with a robust loss of
``energies.losses``, whose scale comes from the data, or by trimming the worst
fraction of the samples.
"""

from typing import Protocol

import numpy as np

from assembly.solvers.batched import PosesResult, solve_poses
from energies.losses import LOSSES, robust_scale
from energies.tolerances import FIT_STEP_TOLERANCE

DEFAULT_LOSS = "truncated"
# scales, in noise deviations: 95% efficiency for Huber and Cauchy; truncation at 3.5
# deviations drops 0.05% of Gaussian residuals, so it is as efficient as least squares
TUNING = {"huber": 1.345, "cauchy": 2.385, "truncated": 3.5}


class SideImplicit(Protocol):
    """What a fit reads of its target (``MeshImplicit``, ``PointsImplicit``, or either
    in a fit's frame): ``scale``, the length a translation is measured in."""

    scale: float

    def side_implicit(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distances ``(n,)`` and their gradients ``(n, 3)`` at ``points (n,
        3)``, all in the target's frame."""


def robust_weights(
    distances: np.ndarray, loss: str | None, trim: float, floor: float
) -> np.ndarray:
    """IRLS weights of the distances of ``K`` poses, each scaled from its own data.

    Parameters
    ----------
    distances : (K, m) float, signed distances of the samples at each pose
    loss : ``None`` (least squares) or a name of ``TUNING``; its scale is ``TUNING``
        times the robust scale of the row's distances
    trim : share of each row's largest distances that weigh nothing (0 for none)
    floor : the least scale of the loss, in the units of ``distances``

    Returns
    -------
    (K, m) float, weights that sum to at most one per row
    """
    weights = np.ones_like(distances)
    if loss is not None:
        scale = TUNING[loss] * robust_scale(distances, floor / TUNING[loss])
        weights = LOSSES[loss](distances**2, scale[:, None])[1]
    if trim > 0:
        cut = np.quantile(np.abs(distances), 1.0 - trim, axis=1)
        weights = np.where(np.abs(distances) <= cut[:, None], weights, 0.0)
    return weights / distances.shape[1]


def fit_rows(
    implicit: SideImplicit, points: np.ndarray, rotations: np.ndarray, translations: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The fit energy's residuals of ``K`` poses: the distances ``(K, m)`` of the samples
    ``points (m, 3)`` placed by ``rotations (K, 3, 3)`` and ``translations (K, 3)``, and
    their Jacobians ``(K, m, 6)`` in the increments (translation, rotation) of each pose."""
    offsets = points @ rotations.transpose(0, 2, 1)
    value, gradient = implicit.side_implicit((offsets + translations[:, None]).reshape(-1, 3))
    gradient = gradient.reshape(offsets.shape)
    jacobian = np.concatenate([gradient, np.cross(offsets, gradient)], axis=2)
    return value.reshape(offsets.shape[:2]), jacobian


def polish_many(
    implicit: SideImplicit,
    points: np.ndarray,
    poses: np.ndarray,
    iterations: int,
    loss: str | None = None,
    trim: float = 0.0,
    floor: float = 0.0,
    tolerance: float = FIT_STEP_TOLERANCE,
    deadline: float | None = None,
) -> PosesResult:
    """Levenberg-Marquardt on the fit energy of ``K`` poses at once.

    Parameters
    ----------
    implicit : the target, in the frame of ``poses``
    points : (m, 3) float, the part's samples, part frame
    poses : (K, 4, 4) float, target from part, the starts
    iterations : at most this many per pose
    loss, trim, floor : the weighting (``robust_weights``)
    tolerance : a pose stops once its step is below this: radians, and
        ``implicit.scale`` for the translation
    deadline : a ``time.perf_counter`` time past which every pose stops

    Returns
    -------
    The ``PosesResult`` of ``solve_poses``: ``path (iterations + 1, K, 4, 4)`` of the
    poses, ``values (K, m)`` the distances at the last, the iterations each took and
    whether its step rule stopped it.
    """

    return solve_poses(
        lambda rotations, translations: fit_rows(implicit, points, rotations, translations),
        lambda distances: robust_weights(distances, loss, trim, floor),
        poses[:, :3, :3],
        poses[:, :3, 3],
        iterations,
        implicit.scale,
        tolerance,
        deadline,
    )
