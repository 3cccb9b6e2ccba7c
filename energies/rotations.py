"""Rotations, rigid poses and the one increment convention every Jacobian follows.

Pose of a part: ``world_from_part = (R, t)``; a point ``p`` in part coordinates is
``x = R p + t`` in the world.

Increment of a free pose: ``delta = (dt, dw)`` in R^6, translation first, both in the
world frame, applied as::

    t <- t + dt
    R <- Exp(dw) R            (rotation left-multiplied, about the part's origin)

so that, to first order,

    dx/d(delta) = [ I, -[R p]x ]        for a point  x = R p + t
    dn/d(delta) = [ 0, -[n]x   ]        for a direction  n = R a

where ``[v]x`` is the skew matrix with ``[v]x w = v x w``. Exp and Log are the
rotation-vector maps of ``scipy.spatial.transform.Rotation``. Quaternions never
cross this API.
"""

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from energies.tolerances import RIGID_ORTHONORMAL, RIGID_RELATIVE, RIGID_ROW, SERIES_ANGLE

POSE_SIZE = 6


def skew(v: npt.ArrayLike) -> np.ndarray:
    """Skew matrices of vectors.

    Parameters
    ----------
    v : (..., 3) float

    Returns
    -------
    (..., 3, 3) float, with ``skew(v) @ w == cross(v, w)``.
    """
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def exp(rotation_vectors: npt.ArrayLike) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` of rotation vectors ``(..., 3)`` in radians."""
    w = np.array(rotation_vectors, dtype=float)  # a copy: Rotation refuses read-only buffers
    flat = Rotation.from_rotvec(w.reshape(-1, 3)).as_matrix()
    return flat.reshape(w.shape[:-1] + (3, 3))


def log(rotations: npt.ArrayLike) -> np.ndarray:
    """Rotation vectors ``(..., 3)`` in radians of rotation matrices ``(..., 3, 3)``."""
    r = np.array(rotations, dtype=float)
    flat = Rotation.from_matrix(r.reshape(-1, 3, 3)).as_rotvec()
    return flat.reshape(r.shape[:-2] + (3,))


def left_jacobian(rotation_vectors: npt.ArrayLike) -> np.ndarray:
    """Left Jacobians ``(..., 3, 3)`` of Exp: ``Exp(w + e) = Exp(J(w) e) Exp(w)`` to first order.

    ``J(w) = I + (1 - cos a)/a^2 [w]x + (a - sin a)/a^3 [w]x^2`` with ``a = |w|``; a
    series near zero.
    """
    w = np.asarray(rotation_vectors, dtype=float)
    a = np.linalg.norm(w, axis=-1)[..., None, None]
    small = a < SERIES_ANGLE
    safe = np.where(small, 1.0, a)
    c1 = np.where(small, 0.5 - a**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    c2 = np.where(small, 1.0 / 6.0 - a**2 / 120.0, (safe - np.sin(safe)) / safe**3)
    k = skew(w)
    return np.eye(3) + c1 * k + c2 * (k @ k)


def retract(
    rotations: np.ndarray, translations: np.ndarray, delta: npt.ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """Apply increments to poses by the convention of this module.

    Parameters
    ----------
    rotations : (..., 3, 3) float
    translations : (..., 3) float
    delta : (..., 6) float, ``(dt, dw)`` in the world frame

    Returns
    -------
    (rotations, translations) of the same shapes, new arrays.
    """
    delta = np.asarray(delta, dtype=float)
    return exp(delta[..., 3:]) @ rotations, translations + delta[..., :3]


def point_jacobian(offsets_world: np.ndarray) -> np.ndarray:
    """``dx/d(delta)`` of world points whose offset from their part origin is ``R p``.

    Parameters
    ----------
    offsets_world : (m, 3) float, ``R p`` (world axes, relative to the part origin)

    Returns
    -------
    (m, 3, 6) float
    """
    m = offsets_world.shape[0]
    jac = np.empty((m, 3, 6))
    jac[:, :, :3] = np.eye(3)
    jac[:, :, 3:] = -skew(offsets_world)
    return jac


def direction_jacobian(directions_world: np.ndarray) -> np.ndarray:
    """``dn/d(delta)`` of rotated directions ``n = R a``: ``(m, 3, 6)``."""
    m = directions_world.shape[0]
    jac = np.zeros((m, 3, 6))
    jac[:, :, 3:] = -skew(directions_world)
    return jac


def matrix_from_pose(rotation: npt.ArrayLike, translation: npt.ArrayLike) -> np.ndarray:
    """4x4 homogeneous ``world_from_part`` from ``R (3, 3)`` and ``t (3,)``."""
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = translation
    return out


def pose_from_matrix(world_from_part: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``(R (3, 3), t (3,))`` of a 4x4 rigid transform; raises ValueError if not rigid."""
    m = np.asarray(world_from_part, dtype=float)
    if m.shape != (4, 4):
        raise ValueError(f"a transform is 4x4, got shape {m.shape}")
    rotation = m[:3, :3]
    if not np.allclose(m[3], [0.0, 0.0, 0.0, 1.0], atol=RIGID_ROW, rtol=RIGID_RELATIVE):
        raise ValueError("the last row of a rigid transform is [0, 0, 0, 1]")
    if (
        not np.allclose(
            rotation @ rotation.T, np.eye(3), atol=RIGID_ORTHONORMAL, rtol=RIGID_RELATIVE
        )
        or np.linalg.det(rotation) < 0
    ):
        raise ValueError("the upper 3x3 block is not a rotation (orthonormal, det +1)")
    return orthonormalize(rotation), m[:3, 3].copy()


def orthonormalize(rotations: np.ndarray) -> np.ndarray:
    """Nearest rotation matrices (by SVD) of nearly orthonormal ``(..., 3, 3)`` matrices."""
    u, _, vt = np.linalg.svd(rotations)
    d = np.sign(np.linalg.det(u @ vt))
    u[..., :, 2] *= d[..., None]
    return u @ vt
