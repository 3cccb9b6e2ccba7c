"""Constraint energies as vectorized residual blocks with exact Jacobians.

A term holds ``count`` instances of one kind of constraint. Each instance reads the
poses of its ``sides`` (for example ``("a", "b")``) and, on some terms, surface
parameters ``(u, v)`` of its ``uv_sides``. ``evaluate`` is given, per side, the
rotations ``(m, 3, 3)`` and translations ``(m, 3)`` of the ``world_from_part`` poses
(arrays that broadcast to ``m`` instances are fine) and, per uv side, ``uv (m, 2)``;
``values`` takes the same and returns the constraint values ``(m, size)`` alone, for
line searches and trial steps; ``evaluate`` returns an ``Evaluation``:

- ``values (m, size)``: the constraint function ``c``;
- ``pose_jacobians``: one ``(m, size, 6)`` block per side, by the increment
  convention of ``energies.rotations``;
- ``uv_jacobians``: one ``(m, size, 2)`` block per uv side.

An equality term is satisfied at ``c = 0`` and its energy is ``sum |c|^2``. An
inequality term (``inequality = True``) is satisfied at ``c >= 0``; as a soft energy it
contributes ``sum min(0, c)^2``. Weights and the stacking into one sparse problem
belong to the caller. Every length is in the meshes' units, every angle in radians.
"""

from collections.abc import Callable, Sequence
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from energies.implicit import MeshImplicit
from energies.rotations import direction_jacobian, point_jacobian, skew
from energies.surfaces import Plane, Surface
from energies.tolerances import MIN_DIRECTION_LENGTH, PARALLEL_SINE

Pose = tuple[np.ndarray, np.ndarray]  # world_from_part of a side: R (m, 3, 3), t (m, 3)
Implicit = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]  # points -> (value, gradient)


class Evaluation(NamedTuple):
    """Constraint values and Jacobian blocks of ``m`` instances of a term."""

    values: np.ndarray  # (m, size)
    pose_jacobians: tuple[np.ndarray, ...]  # per side: (m, size, 6)
    uv_jacobians: tuple[np.ndarray, ...] = ()  # per uv side: (m, size, 2)


@runtime_checkable
class Term(Protocol):
    """What a problem needs of a term: the sides whose poses its instances read, the
    sides whose surface parameters they read, ``size`` rows per instance, whether the
    rows are inequalities, ``count`` instances, and the two evaluations of the module."""

    @property
    def sides(self) -> tuple[str, ...]: ...

    @property
    def uv_sides(self) -> tuple[str, ...]: ...

    @property
    def size(self) -> int: ...

    @property
    def inequality(self) -> bool: ...

    @property
    def count(self) -> int: ...

    def values(self, poses: Sequence[Pose], uv: Sequence[np.ndarray]) -> np.ndarray:
        """Constraint values ``(m, size)`` at the sides' poses and uv ``(m, 2)``."""
        ...

    def evaluate(self, poses: Sequence[Pose], uv: Sequence[np.ndarray]) -> Evaluation:
        """Values and Jacobian blocks at the sides' poses and uv ``(m, 2)``."""
        ...


def _points(rotation, translation, points_part):
    """World points and their offsets ``R p`` from the part origin, both ``(m, 3)``."""
    offsets = np.einsum("...ij,...j->...i", rotation, points_part)
    offsets = np.broadcast_to(offsets, np.broadcast_shapes(offsets.shape, np.shape(translation)))
    return offsets + translation, offsets


def _directions(rotation, directions_part, count):
    out = np.einsum("...ij,...j->...i", rotation, directions_part)
    return np.broadcast_to(out, (count, 3))


def _rows(array, count):
    return np.broadcast_to(np.asarray(array, dtype=float), (count, 3))


def _unit_rows(array, count, name="axis"):
    """``(count, 3)`` unit rows; raises ValueError where a row is zero or not finite."""
    rows = _rows(array, count)
    length = np.linalg.norm(rows, axis=1, keepdims=True)
    bad = ~(np.isfinite(length[:, 0]) & (length[:, 0] >= MIN_DIRECTION_LENGTH))
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{name} {row} must be a non-zero finite 3-vector, got {rows[row].tolist()}"
        )
    return rows / length


def _to_frame(rotation, translation, points_world):
    """Points ``(m, 3)`` in the frame of a pose, and their world offsets from its origin."""
    relative = points_world - translation
    local = np.einsum("...ji,...j->...i", rotation, relative)
    return np.ascontiguousarray(local.reshape(-1, 3)), relative


def _implicit_jacobians(rotation, gradient_local, relative, offsets):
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


class PointToFixed:
    """A point of part ``a`` held at a world target: ``c = x_a - target`` (3 rows)."""

    sides = ("a",)
    uv_sides = ()
    size = 3
    inequality = False

    def __init__(self, points: npt.ArrayLike, targets: npt.ArrayLike) -> None:
        self.points = np.asarray(points, dtype=float).reshape(-1, 3)
        self.count = len(self.points)
        self.targets = _rows(targets, self.count)

    def values(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> np.ndarray:
        ((ra, ta),) = poses
        return _points(ra, ta, self.points)[0] - self.targets

    def evaluate(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> Evaluation:
        ((ra, ta),) = poses
        xa, oa = _points(ra, ta, self.points)
        return Evaluation(xa - self.targets, (point_jacobian(oa),))


class PointToPoint:
    """Two points coincide: ``c = x_a - x_b`` (3 rows)."""

    sides = ("a", "b")
    uv_sides = ()
    size = 3
    inequality = False

    def __init__(self, points_a: npt.ArrayLike, points_b: npt.ArrayLike) -> None:
        self.points_a = np.asarray(points_a, dtype=float).reshape(-1, 3)
        self.count = len(self.points_a)
        self.points_b = _rows(points_b, self.count)

    def values(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> np.ndarray:
        (ra, ta), (rb, tb) = poses
        return _points(ra, ta, self.points_a)[0] - _points(rb, tb, self.points_b)[0]

    def evaluate(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> Evaluation:
        (ra, ta), (rb, tb) = poses
        xa, oa = _points(ra, ta, self.points_a)
        xb, ob = _points(rb, tb, self.points_b)
        return Evaluation(xa - xb, (point_jacobian(oa), -point_jacobian(ob)))


class Mate:
    """Port to port: origins coincide and outward axes are opposed.

    ``c = [o_a + g n_a - o_b, n_a + n_b]`` (6 rows) for a gap ``g`` (``gaps (m,)``, a
    length, default 0: the weld root gap, origins ``g`` apart along ``a``'s axis); with
    ``twists`` (radians) also ``u_b - (cos θ u_a + sin θ n_a x u_a)`` (3 more rows), so
    that ``up_b`` is ``up_a`` turned by θ about ``a``'s outward axis. Axes and ups are in
    part coordinates; the ups are made perpendicular to their axes.
    """

    sides = ("a", "b")
    uv_sides = ()
    inequality = False

    def __init__(
        self,
        origins_a: npt.ArrayLike,
        axes_a: npt.ArrayLike,
        origins_b: npt.ArrayLike,
        axes_b: npt.ArrayLike,
        ups_a: npt.ArrayLike | None = None,
        ups_b: npt.ArrayLike | None = None,
        twists: npt.ArrayLike | None = None,
        gaps: npt.ArrayLike | None = None,
    ) -> None:
        origins_a = np.asarray(origins_a, dtype=float).reshape(-1, 3)
        self.count = m = len(origins_a)
        self.axes_a = _unit_rows(axes_a, m)
        gaps = np.zeros(m) if gaps is None else np.broadcast_to(np.asarray(gaps, float), (m,))
        self.origins_a = origins_a + gaps[:, None] * self.axes_a  # a point of part a
        self.origins_b = _rows(origins_b, m)
        self.axes_b = _unit_rows(axes_b, m)
        self.twisted = twists is not None
        self.size = 9 if self.twisted else 6
        if self.twisted:
            ups_a = _perpendicular(_rows(ups_a, m), self.axes_a)
            self.ups_b = _perpendicular(_rows(ups_b, m), self.axes_b)
            theta = np.broadcast_to(np.asarray(twists, dtype=float), (m,))[:, None]
            self.targets_a = np.cos(theta) * ups_a + np.sin(theta) * np.cross(self.axes_a, ups_a)

    def values(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> np.ndarray:
        (ra, ta), (rb, tb) = poses
        m = self.count
        values = [
            _points(ra, ta, self.origins_a)[0] - _points(rb, tb, self.origins_b)[0],
            _directions(ra, self.axes_a, m) + _directions(rb, self.axes_b, m),
        ]
        if self.twisted:
            values.append(_directions(rb, self.ups_b, m) - _directions(ra, self.targets_a, m))
        return np.concatenate(values, axis=1)

    def evaluate(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> Evaluation:
        (ra, ta), (rb, tb) = poses
        m = self.count
        xa, oa = _points(ra, ta, self.origins_a)
        xb, ob = _points(rb, tb, self.origins_b)
        na = _directions(ra, self.axes_a, m)
        nb = _directions(rb, self.axes_b, m)
        values = [xa - xb, na + nb]
        jac_a = [point_jacobian(oa), direction_jacobian(na)]
        jac_b = [-point_jacobian(ob), direction_jacobian(nb)]
        if self.twisted:
            wa = _directions(ra, self.targets_a, m)
            ub = _directions(rb, self.ups_b, m)
            values.append(ub - wa)
            jac_a.append(-direction_jacobian(wa))
            jac_b.append(direction_jacobian(ub))
        return Evaluation(
            np.concatenate(values, axis=1),
            (np.concatenate(jac_a, axis=1), np.concatenate(jac_b, axis=1)),
        )


class Slope:
    """A direction of part ``a`` falling at a grade to a plane: ``c = n_a . N + sin(atan s)``
    (1 row) for the unit plane normal ``N`` (world) and the grade ``s`` (a fraction,
    0.01 for 1%): ``n_a`` runs downhill at ``atan s`` below the plane."""

    sides = ("a",)
    uv_sides = ()
    size = 1
    inequality = False

    def __init__(
        self, axes: npt.ArrayLike, grades: npt.ArrayLike, normals: npt.ArrayLike = (0.0, 0.0, 1.0)
    ) -> None:
        axes = np.asarray(axes, dtype=float).reshape(-1, 3)
        self.count = len(axes)
        self.axes = _unit_rows(axes, self.count)
        self.normals = _unit_rows(normals, self.count, "normal")
        grades = np.broadcast_to(np.asarray(grades, dtype=float), (self.count,))
        self.drops = np.sin(np.arctan(grades))

    def values(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> np.ndarray:
        ((ra, _),) = poses
        na = _directions(ra, self.axes, self.count)
        return (np.einsum("ij,ij->i", na, self.normals) + self.drops)[:, None]

    def evaluate(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> Evaluation:
        ((ra, _),) = poses
        na = _directions(ra, self.axes, self.count)
        value = np.einsum("ij,ij->i", na, self.normals) + self.drops
        jacobian = np.einsum("mi,mij->mj", self.normals, direction_jacobian(na))[:, None, :]
        return Evaluation(value[:, None], (jacobian,))


def _perpendicular(vectors: np.ndarray, axes: np.ndarray) -> np.ndarray:
    v = vectors - np.einsum("ij,ij->i", vectors, axes)[:, None] * axes
    length = np.linalg.norm(v, axis=1, keepdims=True)
    if np.any(length < PARALLEL_SINE):
        raise ValueError("an up vector is parallel to its port axis")
    return v / length


class AxisParallel:
    """Two directions parallel (either sense): ``c = n_a x n_b`` (3 rows)."""

    sides = ("a", "b")
    uv_sides = ()
    size = 3
    inequality = False

    def __init__(self, axes_a: npt.ArrayLike, axes_b: npt.ArrayLike) -> None:
        self.count = len(np.asarray(axes_a, dtype=float).reshape(-1, 3))
        self.axes_a = _unit_rows(np.asarray(axes_a, dtype=float).reshape(-1, 3), self.count)
        self.axes_b = _unit_rows(axes_b, self.count)

    def values(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> np.ndarray:
        (ra, _), (rb, _) = poses
        return np.cross(
            _directions(ra, self.axes_a, self.count), _directions(rb, self.axes_b, self.count)
        )

    def evaluate(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> Evaluation:
        (ra, _), (rb, _) = poses
        na = _directions(ra, self.axes_a, self.count)
        nb = _directions(rb, self.axes_b, self.count)
        jac_a = np.zeros((self.count, 3, 6))
        jac_b = np.zeros((self.count, 3, 6))
        sa, sb = skew(na), skew(nb)
        jac_a[:, :, 3:] = sb @ sa
        jac_b[:, :, 3:] = -sa @ sb
        return Evaluation(np.cross(na, nb), (jac_a, jac_b))


class Distance:
    """Two points at a given distance: ``c = |x_a - x_b| - value`` (1 row).

    The direction is undefined where the points coincide; there the Jacobian uses the
    world x axis.
    """

    sides = ("a", "b")
    uv_sides = ()
    size = 1
    inequality = False

    def __init__(
        self, points_a: npt.ArrayLike, points_b: npt.ArrayLike, values: npt.ArrayLike
    ) -> None:
        self.points_a = np.asarray(points_a, dtype=float).reshape(-1, 3)
        self.count = len(self.points_a)
        self.points_b = _rows(points_b, self.count)
        self.lengths = np.broadcast_to(np.asarray(values, dtype=float), (self.count,))

    def values(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> np.ndarray:
        (ra, ta), (rb, tb) = poses
        d = _points(ra, ta, self.points_a)[0] - _points(rb, tb, self.points_b)[0]
        return (np.linalg.norm(d, axis=1) - self.lengths)[:, None]

    def evaluate(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> Evaluation:
        (ra, ta), (rb, tb) = poses
        xa, oa = _points(ra, ta, self.points_a)
        xb, ob = _points(rb, tb, self.points_b)
        d = xa - xb
        length = np.linalg.norm(d, axis=1)
        direction = np.where(
            (length > 0)[:, None], d / np.where(length > 0, length, 1.0)[:, None], [1.0, 0.0, 0.0]
        )
        row = direction[:, None, :]
        return Evaluation(
            (length - self.lengths)[:, None],
            (row @ point_jacobian(oa), -(row @ point_jacobian(ob))),
        )


class PointOnSurface:
    """Points of part ``a`` on an implicit surface carried by part ``b``: ``c = I_b(x_a)``.

    ``implicit`` maps points ``(m, 3)`` in ``b``'s frame to ``(value (m,), gradient
    (m, 3))``: any surface of ``energies.surfaces`` or a ``MeshImplicit``. With many
    points (samples of a part) this is the ``fit`` energy.
    """

    sides = ("a", "b")
    uv_sides = ()
    size = 1
    inequality = False

    def __init__(self, points: npt.ArrayLike, implicit: Implicit, offset: float = 0.0) -> None:
        self.points = np.asarray(points, dtype=float).reshape(-1, 3)
        self.count = len(self.points)
        self.implicit = implicit
        self.offset = float(offset)

    def values(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> np.ndarray:
        (ra, ta), (rb, tb) = poses
        local, _ = _to_frame(rb, tb, _points(ra, ta, self.points)[0])
        return (self.implicit(local)[0] - self.offset)[:, None]

    def evaluate(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> Evaluation:
        (ra, ta), (rb, tb) = poses
        xa, oa = _points(ra, ta, self.points)
        local, relative = _to_frame(rb, tb, xa)
        value, gradient_local = self.implicit(local)
        _, jac_a, jac_b = _implicit_jacobians(rb, gradient_local, relative, oa)
        return Evaluation((value - self.offset)[:, None], (jac_a, jac_b))


class NoPenetration(PointOnSurface):
    """Points of part ``a`` stay outside part ``b``: ``c = I_b(x_a) - margin >= 0``."""

    inequality = True

    def __init__(self, points: npt.ArrayLike, implicit: Implicit, margin: float = 0.0) -> None:
        super().__init__(points, implicit, offset=margin)


class SurfaceContact:
    """Two surfaces touch with opposed normals, the contact point sliding on both.

    ``surface_a`` is parametric (``energies.surfaces``); its ``(u, v)`` are unknowns.
    With a parametric ``surface_b`` its ``(u, v)`` are unknowns too and
    ``c = [P_a - P_b, s (N_a + N_b)]`` (6 rows); with a mesh (``MeshImplicit``) as
    ``surface_b`` the point of ``a`` slides on the mesh through its signed distance and
    the mesh normal at the closest point: ``c = [I_b(P_a), s (N_a + N_b)]`` (4 rows).
    ``s = sqrt(normal_weight)``, so the normal part of the energy is
    ``normal_weight * 2 (1 + N_a . N_b)``.
    """

    sides = ("a", "b")
    inequality = False

    def __init__(
        self,
        surface_a: Surface,
        surface_b: Surface | MeshImplicit,
        normal_weight: float = 1.0,
        count: int = 1,
    ) -> None:
        self.surface_a = surface_a
        self.surface_b = surface_b
        self.count = count
        self.normal_scale = float(np.sqrt(normal_weight))
        self.on_mesh = isinstance(surface_b, MeshImplicit)
        self.uv_sides = ("a",) if self.on_mesh else ("a", "b")
        self.size = 4 if self.on_mesh else 6

    def values(self, poses: Sequence[Pose], uv: Sequence[np.ndarray]) -> np.ndarray:
        (ra, ta), (rb, tb) = poses
        m, s = self.count, self.normal_scale
        sample_a = self.surface_a.evaluate(uv[0])
        pa = _points(ra, ta, sample_a.point)[0]
        na = _directions(ra, sample_a.normal, m)
        if isinstance(self.surface_b, MeshImplicit):
            local, _ = _to_frame(rb, tb, pa)
            query = self.surface_b.query(local)
            nb = _directions(rb, query.normal, m)
            return np.concatenate([query.value[:, None], s * (na + nb)], axis=1)
        sample_b = self.surface_b.evaluate(uv[1])
        pb = _points(rb, tb, sample_b.point)[0]
        nb = _directions(rb, sample_b.normal, m)
        return np.concatenate([pa - pb, s * (na + nb)], axis=1)

    def evaluate(self, poses: Sequence[Pose], uv: Sequence[np.ndarray]) -> Evaluation:
        (ra, ta), (rb, tb) = poses
        m, s = self.count, self.normal_scale
        sample_a = self.surface_a.evaluate(uv[0])
        pa, oa = _points(ra, ta, sample_a.point)
        na = _directions(ra, sample_a.normal, m)
        pa_uv = np.einsum("...ij,...jk->...ik", ra, sample_a.point_uv)
        na_uv = np.einsum("...ij,...jk->...ik", ra, sample_a.normal_uv)
        if isinstance(self.surface_b, MeshImplicit):
            return self._on_mesh(self.surface_b, rb, tb, pa, oa, na, pa_uv, na_uv)
        sample_b = self.surface_b.evaluate(uv[1])
        pb, ob = _points(rb, tb, sample_b.point)
        nb = _directions(rb, sample_b.normal, m)
        pb_uv = np.einsum("...ij,...jk->...ik", rb, sample_b.point_uv)
        nb_uv = np.einsum("...ij,...jk->...ik", rb, sample_b.normal_uv)
        values = np.concatenate([pa - pb, s * (na + nb)], axis=1)
        jac_a = np.concatenate([point_jacobian(oa), s * direction_jacobian(na)], axis=1)
        jac_b = np.concatenate([-point_jacobian(ob), s * direction_jacobian(nb)], axis=1)
        uv_a = np.concatenate([pa_uv, s * na_uv], axis=1)
        uv_b = np.concatenate([-pb_uv, s * nb_uv], axis=1)
        return Evaluation(values, (jac_a, jac_b), (uv_a, uv_b))

    def _on_mesh(self, mesh, rb, tb, pa, oa, na, pa_uv, na_uv):
        m, s = self.count, self.normal_scale
        local, relative = _to_frame(rb, tb, pa)
        query = mesh.query(local)
        gradient, jac_a_distance, jac_b_distance = _implicit_jacobians(
            rb, query.gradient, relative, oa
        )
        nb = _directions(rb, query.normal, m)
        values = np.concatenate([query.value[:, None], s * (na + nb)], axis=1)
        jac_a = np.concatenate([jac_a_distance, s * direction_jacobian(na)], axis=1)
        jac_b = np.concatenate([jac_b_distance, s * direction_jacobian(nb)], axis=1)
        uv_a = np.concatenate([gradient[:, None, :] @ pa_uv, s * na_uv], axis=1)
        return Evaluation(values, (jac_a, jac_b), (uv_a,))


class FaceOnPlane:
    """A flat face of part ``b`` seated on a plane of part ``a``, normals opposed.

    The face is given by ``K`` samples ``points (m, K, 3)`` and its outward normal
    ``normals (m, 3)``, both in ``b``'s frame; the plane (``energies.surfaces.Plane``)
    in ``a``'s. ``c = [d_1 .. d_K / sqrt(K), s (N_a + N_b)]`` (``K + 3`` rows) with
    ``d_k = N_a . (x_k - O_a)`` the height of sample ``k`` over the plane and
    ``s = sqrt(normal_weight)``: the energy is the mean squared height of the face
    plus ``normal_weight * 2 (1 + N_a . N_b)``, as for a sliding contact, and it is
    smooth, so that a face seats flat however the plane's part is meshed.
    """

    sides = ("a", "b")
    uv_sides = ()
    inequality = False

    def __init__(
        self,
        plane: Plane,
        points: npt.ArrayLike,
        normals: npt.ArrayLike,
        normal_weight: float = 1.0,
    ) -> None:
        self.plane = plane
        self.points = np.asarray(points, dtype=float)
        self.count, samples = self.points.shape[:2]
        self.normals = np.asarray(normals, dtype=float).reshape(self.count, 3)
        self.size = samples + 3
        self.sample_scale = 1.0 / np.sqrt(samples)
        self.normal_scale = float(np.sqrt(normal_weight))

    def _geometry(self, poses):
        (ra, ta), (rb, tb) = poses
        m = self.count
        ra, rb = np.broadcast_to(ra, (m, 3, 3)), np.broadcast_to(rb, (m, 3, 3))
        origin, origin_offset = _points(ra, ta, self.plane.origin)
        na = _directions(ra, self.plane.axis, m)
        offsets = np.einsum("mij,mkj->mki", rb, self.points)
        samples = offsets + np.broadcast_to(tb, (m, 3))[:, None, :]
        nb = _directions(rb, self.normals, m)
        heights = np.einsum("mki,mi->mk", samples - origin[:, None, :], na)
        values = np.concatenate(
            [self.sample_scale * heights, self.normal_scale * (na + nb)], axis=1
        )
        return values, origin, origin_offset, na, samples, offsets, nb

    def values(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> np.ndarray:
        return self._geometry(poses)[0]

    def evaluate(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> Evaluation:
        values, origin, origin_offset, na, samples, offsets, nb = self._geometry(poses)
        m, k = offsets.shape[:2]
        d_na = direction_jacobian(na)
        height_a = (
            np.einsum("mki,mij->mkj", samples - origin[:, None, :], d_na)
            - np.einsum("mi,mij->mj", na, point_jacobian(origin_offset))[:, None, :]
        )
        points_b = point_jacobian(offsets.reshape(-1, 3)).reshape(m, k, 3, 6)
        height_b = np.einsum("mi,mkij->mkj", na, points_b)
        jac_a = np.concatenate([self.sample_scale * height_a, self.normal_scale * d_na], axis=1)
        jac_b = np.concatenate(
            [self.sample_scale * height_b, self.normal_scale * direction_jacobian(nb)], axis=1
        )
        return Evaluation(values, (jac_a, jac_b))
