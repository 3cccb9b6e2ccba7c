"""How precisely a fitted pose is known: the data's noise, the pose's covariance, and the
freedoms the data leave (a symmetry).

At the fitted pose the samples' distances ``r`` and their Jacobian ``J (m, 6)`` in the
pose's increments (translation, then rotation, in the target's frame) give the
Gauss-Newton normal matrix ``N = J^T W J``, with ``W`` the robust loss's weights there
(an outlier weighs nothing). The noise is the weighted rms of the distances, with the
six freedoms of the pose taken off the count, and the covariance ``noise^2 N^-1``.

A direction in which ``N`` is below ``SYMMETRY_RATIO`` of its largest eigenvalue is one
the data do not fix: a spin about the axis of a round part, a slide along a straight.
The pose is then determined up to that symmetry; the covariance and the stopping rule
are taken in the other directions (the pseudo-inverse), where the Gauss-Newton step at
the pose is below the fit's step tolerance.
"""

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from assembly.fitting.polish import SideImplicit, fit_rows, robust_weights
from energies.tolerances import SETTLE_SLACK, SYMMETRY_RATIO

POSE_SIZE = 6  # a pose's freedoms: translation and rotation
NORMAL_95 = 1.959963984540054  # a 95% half-width in standard deviations of a normal
SETTLE_STEPS = 10  # Gauss-Newton steps at most, up to a symmetry
FREE_SHARE = 0.01  # of a unit free direction: an axis it moves by more is unbounded


@dataclass(frozen=True)
class Precision:
    """The precision of a fitted pose (lengths in the units of the points it was taken on:
    a fit's frame's target diagonals, or the target's units once turned).

    ``noise``: the weighted rms of the distances; ``covariance (6, 6)`` of the pose's
    increment (translation, rotation in radians) in the directions the data fix;
    ``free (k, 6)``: unit directions they do not fix; ``step (6,)``: the Gauss-Newton
    step there, in the fixed directions.
    """

    noise: float
    covariance: np.ndarray
    free: np.ndarray
    step: np.ndarray

    def changed(self, change: np.ndarray, length: float) -> "Precision":
        """This precision in other increments, ``change (6, 6)`` times these, with its
        lengths (the noise) times ``length``."""
        free = self.free @ change.T
        if len(free):
            free = free / np.linalg.norm(free, axis=1, keepdims=True)
        covariance = change @ self.covariance @ change.T
        return Precision(length * self.noise, covariance, free, change @ self.step)

    def settled(self, tolerance: float) -> bool:
        """Whether the step is below ``tolerance`` in translation and in rotation."""
        return bool(
            np.linalg.norm(self.step[:3]) <= tolerance
            and np.linalg.norm(self.step[3:]) <= tolerance
        )


def precision(
    implicit: SideImplicit,
    points: np.ndarray,
    pose: np.ndarray,
    loss: str | None,
    trim: float,
    floor: float,
) -> Precision:
    """The ``Precision`` of ``pose (4, 4)`` (target from part, the fit's frame) for the
    part's samples ``points (m, 3)`` on the target ``implicit``, weighted as the fit
    weighs them (``polish.robust_weights`` with ``loss``, ``trim`` and ``floor``)."""
    distances, jacobian = fit_rows(implicit, points, pose[None, :3, :3], pose[None, :3, 3])
    distances, jacobian = distances[0], jacobian[0]
    weights = robust_weights(distances[None], loss, trim, floor)[0] * len(points)
    counted = float(weights.sum())
    noise = float(np.sqrt(weights @ distances**2 / max(counted - POSE_SIZE, 1.0)))
    normal = jacobian.T @ (weights[:, None] * jacobian)
    values, vectors = np.linalg.eigh(normal)
    fixed = values > SYMMETRY_RATIO * values.max(initial=0.0)
    inverse = (vectors[:, fixed] / values[fixed]) @ vectors[:, fixed].T
    step = -inverse @ (jacobian.T @ (weights * distances))
    return Precision(noise, noise**2 * inverse, vectors[:, ~fixed].T, step)


def settle(
    implicit: SideImplicit,
    points: np.ndarray,
    pose: np.ndarray,
    loss: str | None,
    trim: float,
    floor: float,
    tolerance: float,
) -> tuple[np.ndarray, Precision, int]:
    """Gauss-Newton steps in the directions the data fix, from ``pose (4, 4)``, until the
    step is below ``tolerance`` (``Precision.settled``) or ``SETTLE_STEPS`` are taken:
    where a refinement ran out of iterations drifting along a symmetry, the rest of the
    pose converges quadratically. Returns the pose, its ``Precision`` and the steps
    taken. A step that would raise the noise (the weighted rms distance, its weights
    taken again at the new pose) beyond round-off is not taken."""
    known = precision(implicit, points, pose, loss, trim, floor)
    steps = 0
    while steps < SETTLE_STEPS and len(known.free) and not known.settled(tolerance):
        moved = pose.copy()
        moved[:3, :3] = Rotation.from_rotvec(known.step[3:]).as_matrix() @ pose[:3, :3]
        moved[:3, 3] = pose[:3, 3] + known.step[:3]
        after = precision(implicit, points, moved, loss, trim, floor)
        if after.noise > known.noise * (1.0 + SETTLE_SLACK):
            break
        pose, known, steps = moved, after, steps + 1
    return pose, known, steps


def symmetry_of(free: np.ndarray) -> str | None:
    """The words for the freedoms ``free (k, 6)`` the data leave: each a ``spin about
    (x, y, z)`` (its rotation outweighs its translation, part sizes being about one in
    a fit's frame) or a ``slide along (x, y, z)``; ``None`` where there are none."""
    words = []
    for direction in free:
        turn, shift = direction[3:], direction[:3]
        kind, axis = (
            ("spin about", turn)
            if np.linalg.norm(turn) >= np.linalg.norm(shift)
            else ("slide along", shift)
        )
        axis = axis / np.linalg.norm(axis)
        axis = np.round(axis * np.sign(axis[np.argmax(np.abs(axis))]), 3) + 0.0  # one sign
        words.append(f"{kind} ({axis[0]:.3f}, {axis[1]:.3f}, {axis[2]:.3f})")
    return ", ".join(words) or None


def plus_minus(covariance: np.ndarray, free: np.ndarray | None = None, size: float = 1.0) -> dict:
    """The 95% half-widths of a fitted pose along each axis of the target's frame, from
    its ``covariance (6, 6)`` (translation in target units, rotation in radians):
    ``position`` in target units and ``angle`` in degrees, about each axis. An axis
    that a direction of ``free (k, 6)`` (the data leave it; same increments) moves by
    more than ``FREE_SHARE`` of that direction is unbounded: ``None``; translations are
    measured in the part's ``size`` (its diagonal, target units), so a spin about an
    axis a hair off the part's origin leaves its position bounded."""
    deviations = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    half = np.r_[NORMAL_95 * deviations[:3], np.degrees(NORMAL_95 * deviations[3:])]
    moved = np.zeros(6, dtype=bool)
    if free is not None and len(free):
        scaled = np.asarray(free, dtype=float) / np.r_[np.full(3, size), np.ones(3)]
        scaled = scaled / np.linalg.norm(scaled, axis=1, keepdims=True)
        moved = np.abs(scaled).max(axis=0) > FREE_SHARE
    shown = [None if m else float(h) for h, m in zip(half, moved, strict=True)]
    return {"position": shown[:3], "angle": shown[3:]}
