"""How well a pose fits, and how far apart two poses are."""

import numpy as np

from energies.rotations import log

INLIER_DISTANCE = 0.01  # of the target's bounding box diagonal
TRIMMED_KEEP = 0.8  # the share of the nearest samples that a trimmed rms is taken over


def trimmed_rms(distances: np.ndarray, keep: float = TRIMMED_KEEP) -> np.ndarray:
    """RMS of the smallest ``keep`` fraction of distances, per row.

    Parameters
    ----------
    distances : (K, m) float, signed distances of ``m`` samples at each of ``K`` poses
        (target units, or target diagonals in a fit's frame)
    keep : share of the samples, nearest first, that count (at least one)

    Returns
    -------
    (K,) float, in the units of ``distances``
    """
    count = max(1, int(keep * distances.shape[-1]))
    part = np.sort(np.abs(distances), axis=-1)[..., :count]
    return np.sqrt(np.mean(part**2, axis=-1))


def inlier_share(distances: np.ndarray, inlier_distance: float) -> float:
    """The share of ``distances`` (any shape, target units) at most ``inlier_distance``
    (target units) in size."""
    return float(np.mean(np.abs(distances) <= inlier_distance))


def rotation_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """The angle (degrees) of the rotation between poses ``a (4, 4)`` and ``b (4, 4)``
    of one frame."""
    return float(np.degrees(np.linalg.norm(log(a[:3, :3] @ b[:3, :3].T))))


def pose_error(estimate: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """``(rotation error in degrees, translation error)`` between two poses.

    Parameters
    ----------
    estimate, truth : (4, 4) float, ``world_from_part`` of the same part

    Returns
    -------
    The angle of the rotation between them (degrees) and the distance between their
    translations (world units).
    """
    return rotation_angle_deg(estimate, truth), float(
        np.linalg.norm(estimate[:3, 3] - truth[:3, 3])
    )
