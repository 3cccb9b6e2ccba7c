"""Parametric surfaces with their analytic signed distance.

Every surface lives in part coordinates and offers, vectorized over ``m`` parameter
pairs ``uv : (m, 2)``:

- ``evaluate(uv) -> SurfaceSample``: the point ``P(u, v)``, the unit outward normal
  ``N(u, v)`` and their derivatives ``dP/d(u, v)`` and ``dN/d(u, v)`` as ``(m, 3, 2)``
  arrays (column 0 is ``d/du``, column 1 is ``d/dv``);
- ``implicit(points) -> (value (m,), gradient (m, 3))``: the signed distance to the
  (unbounded) surface, negative inside, and its gradient;
- ``project(points) -> uv (m, 2)``: parameters of the closest point, for starting a
  sliding contact.

Angles ``u`` (and ``v`` on sphere and torus) are in radians; lengths in the part's units.
The plane and the cylinder are unbounded; ``v`` on a cylinder is the height along its
axis, on a cone the slant distance from the apex.
"""

import copy
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from energies.tolerances import MIN_DIRECTION_LENGTH, TINY


class SurfaceSample(NamedTuple):
    """Points, unit normals and their (u, v) derivatives on a parametric surface."""

    point: np.ndarray  # (m, 3)
    normal: np.ndarray  # (m, 3)
    point_uv: np.ndarray  # (m, 3, 2)
    normal_uv: np.ndarray  # (m, 3, 2)


def unit(vector: npt.ArrayLike, name: str = "vector") -> np.ndarray:
    """``vector / |vector|`` as float (3,); raises ValueError for a zero or non-finite one."""
    v = np.asarray(vector, dtype=float).reshape(3)
    length = np.linalg.norm(v)
    if not np.isfinite(length) or length < MIN_DIRECTION_LENGTH:
        raise ValueError(f"{name} must be a non-zero finite 3-vector, got {v.tolist()}")
    return v / length


def orthonormal_frame(axis: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors ``(e1, e2)`` with ``(e1, e2, axis)`` a right-handed frame."""
    a = unit(axis, "axis")
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(helper, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(a, e1)


def _radial(e1, e2, u):
    """Unit radial directions ``cos u e1 + sin u e2`` and their u-derivative, (m, 3) each."""
    c, s = np.cos(u)[:, None], np.sin(u)[:, None]
    return c * e1 + s * e2, -s * e1 + c * e2


def _cylindrical(points, origin, axis, e1, e2):
    """Axial height, radial distance and unit radial direction of points about an axis."""
    d = np.asarray(points, dtype=float) - origin
    z = d @ axis
    radial = d - z[:, None] * axis
    rho = np.linalg.norm(radial, axis=1)
    safe = np.where(rho > TINY, rho, 1.0)
    direction = np.where((rho > TINY)[:, None], radial / safe[:, None], e1)
    return z, rho, direction


def _uv(uv):
    uv = np.asarray(uv, dtype=float).reshape(-1, 2)
    return uv[:, 0], uv[:, 1]


class Plane:
    """``P = point + u e1 + v e2``, normal ``normal``."""

    def __init__(self, point: npt.ArrayLike, normal: npt.ArrayLike) -> None:
        self.origin = np.asarray(point, dtype=float).reshape(3)
        self.axis = unit(normal, "normal")
        self.e1, self.e2 = orthonormal_frame(self.axis)

    def evaluate(self, uv: npt.ArrayLike) -> SurfaceSample:
        u, v = _uv(uv)
        m = u.shape[0]
        point = self.origin + u[:, None] * self.e1 + v[:, None] * self.e2
        point_uv = np.broadcast_to(np.stack([self.e1, self.e2], axis=1), (m, 3, 2)).copy()
        normal = np.broadcast_to(self.axis, (m, 3)).copy()
        return SurfaceSample(point, normal, point_uv, np.zeros((m, 3, 2)))

    def implicit(self, points: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        d = np.asarray(points, dtype=float) - self.origin
        return d @ self.axis, np.broadcast_to(self.axis, d.shape).copy()

    def project(self, points: npt.ArrayLike) -> np.ndarray:
        d = np.asarray(points, dtype=float) - self.origin
        return np.stack([d @ self.e1, d @ self.e2], axis=1)


class Cylinder:
    """``P = point + radius (cos u e1 + sin u e2) + v axis``, normal pointing away from the axis."""

    def __init__(self, point: npt.ArrayLike, axis: npt.ArrayLike, radius: float) -> None:
        self.origin = np.asarray(point, dtype=float).reshape(3)
        self.axis = unit(axis, "axis")
        self.radius = float(radius)
        if not self.radius > 0:
            raise ValueError(f"radius must be positive, got {radius}")
        self.e1, self.e2 = orthonormal_frame(self.axis)

    def evaluate(self, uv: npt.ArrayLike) -> SurfaceSample:
        u, v = _uv(uv)
        n, n_u = _radial(self.e1, self.e2, u)
        point = self.origin + self.radius * n + v[:, None] * self.axis
        point_uv = np.stack([self.radius * n_u, np.broadcast_to(self.axis, n.shape)], axis=2)
        normal_uv = np.stack([n_u, np.zeros_like(n)], axis=2)
        return SurfaceSample(point, n, point_uv, normal_uv)

    def implicit(self, points: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        _, rho, direction = _cylindrical(points, self.origin, self.axis, self.e1, self.e2)
        return rho - self.radius, direction

    def project(self, points: npt.ArrayLike) -> np.ndarray:
        z, _, direction = _cylindrical(points, self.origin, self.axis, self.e1, self.e2)
        return np.stack([np.arctan2(direction @ self.e2, direction @ self.e1), z], axis=1)


class Sphere:
    """``P = center + radius (cos v cos u e1 + cos v sin u e2 + sin v axis)``.

    ``u`` is the longitude, ``v`` the latitude; ``axis`` points to the pole.
    """

    def __init__(
        self, center: npt.ArrayLike, radius: float, axis: npt.ArrayLike = (0.0, 0.0, 1.0)
    ) -> None:
        self.origin = np.asarray(center, dtype=float).reshape(3)
        self.radius = float(radius)
        if not self.radius > 0:
            raise ValueError(f"radius must be positive, got {radius}")
        self.axis = unit(axis, "axis")
        self.e1, self.e2 = orthonormal_frame(self.axis)

    def evaluate(self, uv: npt.ArrayLike) -> SurfaceSample:
        u, v = _uv(uv)
        radial, radial_u = _radial(self.e1, self.e2, u)
        cv, sv = np.cos(v)[:, None], np.sin(v)[:, None]
        n = cv * radial + sv * self.axis
        n_u = cv * radial_u
        n_v = -sv * radial + cv * self.axis
        normal_uv = np.stack([n_u, n_v], axis=2)
        return SurfaceSample(self.origin + self.radius * n, n, self.radius * normal_uv, normal_uv)

    def implicit(self, points: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        d = np.asarray(points, dtype=float) - self.origin
        r = np.linalg.norm(d, axis=1)
        safe = np.where(r > TINY, r, 1.0)
        gradient = np.where((r > TINY)[:, None], d / safe[:, None], self.axis)
        return r - self.radius, gradient

    def project(self, points: npt.ArrayLike) -> np.ndarray:
        d = np.asarray(points, dtype=float) - self.origin
        z = d @ self.axis
        return np.stack(
            [
                np.arctan2(d @ self.e2, d @ self.e1),
                np.arctan2(z, np.hypot(d @ self.e1, d @ self.e2)),
            ],
            axis=1,
        )


class Torus:
    """``P = center + (R + r cos v)(cos u e1 + sin u e2) + r sin v axis``.

    ``R`` is the major radius (of the centre circle), ``r`` the minor one (of the tube).
    """

    def __init__(
        self, center: npt.ArrayLike, axis: npt.ArrayLike, major_radius: float, minor_radius: float
    ) -> None:
        self.origin = np.asarray(center, dtype=float).reshape(3)
        self.axis = unit(axis, "axis")
        self.major_radius = float(major_radius)
        self.minor_radius = float(minor_radius)
        if not 0 < self.minor_radius < self.major_radius:
            raise ValueError(
                f"a torus needs 0 < minor_radius < major_radius, got {minor_radius}, {major_radius}"
            )
        self.e1, self.e2 = orthonormal_frame(self.axis)

    def evaluate(self, uv: npt.ArrayLike) -> SurfaceSample:
        u, v = _uv(uv)
        radial, radial_u = _radial(self.e1, self.e2, u)
        cv, sv = np.cos(v)[:, None], np.sin(v)[:, None]
        n = cv * radial + sv * self.axis
        n_u = cv * radial_u
        n_v = -sv * radial + cv * self.axis
        point = self.origin + self.major_radius * radial + self.minor_radius * n
        point_uv = np.stack(
            [self.major_radius * radial_u + self.minor_radius * n_u, self.minor_radius * n_v],
            axis=2,
        )
        return SurfaceSample(point, n, point_uv, np.stack([n_u, n_v], axis=2))

    def implicit(self, points: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        z, rho, direction = _cylindrical(points, self.origin, self.axis, self.e1, self.e2)
        tube = (rho - self.major_radius)[:, None] * direction + z[:, None] * self.axis
        length = np.linalg.norm(tube, axis=1)
        safe = np.where(length > TINY, length, 1.0)
        gradient = np.where((length > TINY)[:, None], tube / safe[:, None], direction)
        return length - self.minor_radius, gradient

    def project(self, points: npt.ArrayLike) -> np.ndarray:
        z, rho, direction = _cylindrical(points, self.origin, self.axis, self.e1, self.e2)
        u = np.arctan2(direction @ self.e2, direction @ self.e1)
        return np.stack([u, np.arctan2(z, rho - self.major_radius)], axis=1)


class Cone:
    """``P = apex + v (cos a axis + sin a (cos u e1 + sin u e2))``, a the half angle (radians).

    One nappe, opening along ``axis``; ``v >= 0`` is the slant distance from the apex.
    """

    def __init__(self, apex: npt.ArrayLike, axis: npt.ArrayLike, half_angle: float) -> None:
        self.origin = np.asarray(apex, dtype=float).reshape(3)
        self.axis = unit(axis, "axis")
        self.half_angle = float(half_angle)
        if not 0 < self.half_angle < np.pi / 2:
            raise ValueError(
                f"half_angle must lie strictly between 0 and 90 degrees, got {half_angle}"
            )
        self.e1, self.e2 = orthonormal_frame(self.axis)

    def evaluate(self, uv: npt.ArrayLike) -> SurfaceSample:
        u, v = _uv(uv)
        ca, sa = np.cos(self.half_angle), np.sin(self.half_angle)
        radial, radial_u = _radial(self.e1, self.e2, u)
        generator = ca * self.axis + sa * radial
        point = self.origin + v[:, None] * generator
        normal = -sa * self.axis + ca * radial
        point_uv = np.stack([v[:, None] * sa * radial_u, generator], axis=2)
        normal_uv = np.stack([ca * radial_u, np.zeros_like(normal)], axis=2)
        return SurfaceSample(point, normal, point_uv, normal_uv)

    def implicit(self, points: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        ca, sa = np.cos(self.half_angle), np.sin(self.half_angle)
        d = np.asarray(points, dtype=float) - self.origin
        z, rho, direction = _cylindrical(points, self.origin, self.axis, self.e1, self.e2)
        on_generator = z * ca + rho * sa >= 0
        r = np.linalg.norm(d, axis=1)
        safe = np.where(r > TINY, r, 1.0)
        value = np.where(on_generator, rho * ca - z * sa, r)
        gradient = np.where(
            on_generator[:, None], ca * direction - sa * self.axis, d / safe[:, None]
        )
        return value, gradient

    def project(self, points: npt.ArrayLike) -> np.ndarray:
        z, rho, direction = _cylindrical(points, self.origin, self.axis, self.e1, self.e2)
        ca, sa = np.cos(self.half_angle), np.sin(self.half_angle)
        u = np.arctan2(direction @ self.e2, direction @ self.e1)
        return np.stack([u, np.maximum(z * ca + rho * sa, 0.0)], axis=1)


Surface = Plane | Cylinder | Sphere | Torus | Cone  # the parametric surfaces
SURFACES: dict[str, type[Surface]] = {
    "plane": Plane,
    "cylinder": Cylinder,
    "sphere": Sphere,
    "torus": Torus,
    "cone": Cone,
}


LENGTHS = ("origin", "radius", "major_radius", "minor_radius")  # what a change of units scales


def scaled(surface: Surface, factor: float) -> Surface:
    """A copy of a surface of this module with its lengths multiplied by ``factor > 0``
    (a change of units: directions and angles stay)."""
    out = copy.copy(surface)
    for name in LENGTHS:
        if hasattr(out, name):
            setattr(out, name, factor * getattr(out, name))
    return out
