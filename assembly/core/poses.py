"""Rigid transforms ``world_from_part`` (4x4, trimesh's convention), checked in bulk."""

import numpy as np
import numpy.typing as npt

from energies.rotations import orthonormalize, pose_from_matrix
from energies.tolerances import RIGID_ORTHONORMAL, RIGID_RELATIVE, RIGID_ROW


def poses_from_matrices(world_from_part: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``(R (P, 3, 3), t (P, 3))`` of rigid transforms ``(P, 4, 4)``, all checked at once.

    Raises ValueError naming the first that is not rigid.
    """
    m = check_rigid(world_from_part)
    return orthonormalize(m[:, :3, :3]), m[:, :3, 3].copy()


def check_rigid(world_from_part: npt.ArrayLike) -> np.ndarray:
    """Transforms ``(P, 4, 4)`` as a float array, checked as ``pose_from_matrix`` checks
    one; raises its ValueError for the first that is not rigid."""
    m = np.asarray(world_from_part, dtype=float).reshape(-1, 4, 4)
    rotation = m[:, :3, :3]
    last = np.array([0.0, 0.0, 0.0, 1.0])
    bottom = ~np.all(np.abs(m[:, 3] - last) <= RIGID_ROW + RIGID_RELATIVE * last, axis=1)
    gram = np.abs(
        rotation @ np.swapaxes(rotation, 1, 2) - np.eye(3)
    ) <= RIGID_ORTHONORMAL + RIGID_RELATIVE * np.eye(3)
    bad = bottom | ~np.all(gram, axis=(1, 2)) | ~(np.linalg.det(rotation) >= 0)
    if bad.any():
        first = int(np.argmax(bad))
        pose_from_matrix(m[first])
        raise ValueError(f"transform {first} is not rigid")
    return m
