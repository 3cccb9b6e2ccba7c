"""Feature geometry that the terms share: features of a part in world axes, points in
a part's frame, the Jacobians of an implicit value, and the angles that rows of
values stand for. Arrays are ``(m, 3)`` rows, one per instance; lengths in the
meshes' units, angles in radians."""

import numpy as np

from energies.tolerances import MIN_DIRECTION_LENGTH, PARALLEL_SINE


def norms(values: np.ndarray) -> np.ndarray:
    """``(m,)`` the length of each row of ``values (m, k)``."""
    return np.linalg.norm(values, axis=1)


def opposed_angle(sums: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """``(m,)`` radians between ``n_a`` and ``-n_b`` from rows ``scale (n_a + n_b)``
    (``|n_a + n_b| = 2 sin(angle / 2)``)."""
    return 2.0 * np.arcsin(np.clip(norms(sums) / (2.0 * scale), 0.0, 1.0))


def world_points(rotation, translation, points_part):
    """World points and their offsets ``R p`` from the part origin, both ``(m, 3)``."""
    offsets = np.einsum("...ij,...j->...i", rotation, points_part)
    offsets = np.broadcast_to(offsets, np.broadcast_shapes(offsets.shape, np.shape(translation)))
    return offsets + translation, offsets


def world_directions(rotation, directions_part, count):
    """``(count, 3)`` directions of a part in world axes."""
    out = np.einsum("...ij,...j->...i", rotation, directions_part)
    return np.broadcast_to(out, (count, 3))


def rows(array, count):
    """``(count, 3)`` float rows of a 3-vector or of ``count`` of them."""
    return np.broadcast_to(np.asarray(array, dtype=float), (count, 3))


def unit_rows(array, count, name="axis"):
    """``(count, 3)`` unit rows; raises ValueError where a row is zero or not finite."""
    given = rows(array, count)
    length = np.linalg.norm(given, axis=1, keepdims=True)
    bad = ~(np.isfinite(length[:, 0]) & (length[:, 0] >= MIN_DIRECTION_LENGTH))
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{name} {row} must be a non-zero finite 3-vector, got {given[row].tolist()}"
        )
    return given / length


def to_frame(rotation, translation, points_world):
    """Points ``(m, 3)`` in the frame of a pose, and their world offsets from its origin."""
    relative = points_world - translation
    local = np.einsum("...ji,...j->...i", rotation, relative)
    return np.ascontiguousarray(local.reshape(-1, 3)), relative


def implicit_jacobians(rotation, gradient_local, relative, offsets):
    """Derivatives of an implicit value at ``x_a`` carried by part ``b``.

    Parameters
    ----------
    rotation : (m, 3, 3) or (3, 3), ``b``'s rotation
    gradient_local : (m, 3), gradient in ``b``'s frame
    relative : (m, 3), ``x_a - t_b`` in world axes
    offsets : (m, 3), ``R_a p`` in world axes

    Returns
    -------
    gradient (m, 3) in world axes, and the ``(m, 1, 6)`` blocks of sides ``a`` and ``b``.
    """
    gradient = np.broadcast_to(
        np.einsum("...ij,...j->...i", rotation, gradient_local), relative.shape
    )
    m = relative.shape[0]
    jac_a = np.empty((m, 1, 6))
    jac_a[:, 0, :3] = gradient
    jac_a[:, 0, 3:] = np.cross(offsets, gradient)
    jac_b = np.empty((m, 1, 6))
    jac_b[:, 0, :3] = -gradient
    jac_b[:, 0, 3:] = np.cross(gradient, relative)
    return gradient, jac_a, jac_b


def perpendicular(vectors: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """``(m, 3)`` unit rows of ``vectors`` made perpendicular to unit ``axes``; raises
    ValueError where a vector is parallel to its axis."""
    v = vectors - np.einsum("ij,ij->i", vectors, axes)[:, None] * axes
    length = np.linalg.norm(v, axis=1, keepdims=True)
    if np.any(length < PARALLEL_SINE):
        raise ValueError("an up vector is parallel to its port axis")
    return v / length
