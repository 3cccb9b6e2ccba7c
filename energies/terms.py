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

The terms here also turn values into what they miss by, per instance: ``errors``
gives an ``Errors`` of the distance (length units) and the angle (radians) where the
term has them (a term of one's own may leave it out).

An equality term is satisfied at ``c = 0`` and its energy is ``sum |c|^2``. An
inequality term (``inequality = True``) is satisfied at ``c >= 0``; as a soft energy it
contributes ``sum min(0, c)^2``. Weights and the stacking into one sparse problem
belong to the caller. Every length is in the meshes' units, every angle in radians.
The contact terms are in ``energies.contacts``.
"""

from collections.abc import Callable, Sequence
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from energies.frames import (
    implicit_jacobians,
    norms,
    opposed_angle,
    perpendicular,
    rows,
    to_frame,
    unit_rows,
    world_directions,
    world_points,
)
from energies.rotations import direction_jacobian, point_jacobian, skew

Pose = tuple[np.ndarray, np.ndarray]  # world_from_part of a side: R (m, 3, 3), t (m, 3)
Implicit = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]  # points -> (value, gradient)


class Evaluation(NamedTuple):
    """Constraint values and Jacobian blocks of ``m`` instances of a term."""

    values: np.ndarray  # (m, size)
    pose_jacobians: tuple[np.ndarray, ...]  # per side: (m, size, 6)
    uv_jacobians: tuple[np.ndarray, ...] = ()  # per uv side: (m, size, 2)


class Errors(NamedTuple):
    """What ``m`` instances of a term miss by: ``position (m,)`` in length units and
    ``angle (m,)`` in radians, ``None`` where the term has no such part; ``offset
    (m, 3)``, where the position miss is between two points, the world vector from
    side ``b``'s point (or the target) to side ``a``'s."""

    position: np.ndarray | None = None
    angle: np.ndarray | None = None
    offset: np.ndarray | None = None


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


class PointToFixed:
    """A point of part ``a`` held at a world target: ``c = x_a - target`` (3 rows)."""

    sides = ("a",)
    uv_sides = ()
    size = 3
    inequality = False

    def __init__(self, points: npt.ArrayLike, targets: npt.ArrayLike) -> None:
        self.points = np.asarray(points, dtype=float).reshape(-1, 3)
        self.count = len(self.points)
        self.targets = rows(targets, self.count)

    def values(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> np.ndarray:
        ((ra, ta),) = poses
        return world_points(ra, ta, self.points)[0] - self.targets

    def evaluate(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> Evaluation:
        ((ra, ta),) = poses
        xa, oa = world_points(ra, ta, self.points)
        return Evaluation(xa - self.targets, (point_jacobian(oa),))

    def errors(self, values: np.ndarray) -> Errors:
        """The distance between the points."""
        return Errors(position=norms(values), offset=values)


class PointToPoint:
    """Two points coincide: ``c = x_a - x_b`` (3 rows)."""

    sides = ("a", "b")
    uv_sides = ()
    size = 3
    inequality = False

    def __init__(self, points_a: npt.ArrayLike, points_b: npt.ArrayLike) -> None:
        self.points_a = np.asarray(points_a, dtype=float).reshape(-1, 3)
        self.count = len(self.points_a)
        self.points_b = rows(points_b, self.count)

    def values(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> np.ndarray:
        (ra, ta), (rb, tb) = poses
        return world_points(ra, ta, self.points_a)[0] - world_points(rb, tb, self.points_b)[0]

    def evaluate(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> Evaluation:
        (ra, ta), (rb, tb) = poses
        xa, oa = world_points(ra, ta, self.points_a)
        xb, ob = world_points(rb, tb, self.points_b)
        return Evaluation(xa - xb, (point_jacobian(oa), -point_jacobian(ob)))

    def errors(self, values: np.ndarray) -> Errors:
        """The distance between the points."""
        return Errors(position=norms(values), offset=values)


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
        self.axes_a = unit_rows(axes_a, m)
        gaps = np.zeros(m) if gaps is None else np.broadcast_to(np.asarray(gaps, float), (m,))
        self.origins_a = origins_a + gaps[:, None] * self.axes_a  # a point of part a
        self.origins_b = rows(origins_b, m)
        self.axes_b = unit_rows(axes_b, m)
        self.twisted = twists is not None
        self.size = 9 if self.twisted else 6
        if self.twisted:
            ups_a = perpendicular(rows(ups_a, m), self.axes_a)
            self.ups_b = perpendicular(rows(ups_b, m), self.axes_b)
            theta = np.broadcast_to(np.asarray(twists, dtype=float), (m,))[:, None]
            self.targets_a = np.cos(theta) * ups_a + np.sin(theta) * np.cross(self.axes_a, ups_a)

    def values(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> np.ndarray:
        (ra, ta), (rb, tb) = poses
        m = self.count
        values = [
            world_points(ra, ta, self.origins_a)[0] - world_points(rb, tb, self.origins_b)[0],
            world_directions(ra, self.axes_a, m) + world_directions(rb, self.axes_b, m),
        ]
        if self.twisted:
            values.append(
                world_directions(rb, self.ups_b, m) - world_directions(ra, self.targets_a, m)
            )
        return np.concatenate(values, axis=1)

    def evaluate(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> Evaluation:
        (ra, ta), (rb, tb) = poses
        m = self.count
        xa, oa = world_points(ra, ta, self.origins_a)
        xb, ob = world_points(rb, tb, self.origins_b)
        na = world_directions(ra, self.axes_a, m)
        nb = world_directions(rb, self.axes_b, m)
        values = [xa - xb, na + nb]
        jac_a = [point_jacobian(oa), direction_jacobian(na)]
        jac_b = [-point_jacobian(ob), direction_jacobian(nb)]
        if self.twisted:
            wa = world_directions(ra, self.targets_a, m)
            ub = world_directions(rb, self.ups_b, m)
            values.append(ub - wa)
            jac_a.append(-direction_jacobian(wa))
            jac_b.append(direction_jacobian(ub))
        return Evaluation(
            np.concatenate(values, axis=1),
            (np.concatenate(jac_a, axis=1), np.concatenate(jac_b, axis=1)),
        )

    def errors(self, values: np.ndarray) -> Errors:
        """The distance between the origins (the gap taken off); the larger of the angle
        between the axes' opposition and, with a twist, that of the ups."""
        angle = opposed_angle(values[:, 3:6])
        if self.twisted:
            angle = np.maximum(angle, opposed_angle(values[:, 6:9]))
        return Errors(position=norms(values[:, :3]), angle=angle, offset=values[:, :3])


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
        self.axes = unit_rows(axes, self.count)
        self.normals = unit_rows(normals, self.count, "normal")
        grades = np.broadcast_to(np.asarray(grades, dtype=float), (self.count,))
        self.drops = np.sin(np.arctan(grades))

    def values(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> np.ndarray:
        ((ra, _),) = poses
        na = world_directions(ra, self.axes, self.count)
        return (np.einsum("ij,ij->i", na, self.normals) + self.drops)[:, None]

    def evaluate(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> Evaluation:
        ((ra, _),) = poses
        na = world_directions(ra, self.axes, self.count)
        value = np.einsum("ij,ij->i", na, self.normals) + self.drops
        jacobian = np.einsum("mi,mij->mj", self.normals, direction_jacobian(na))[:, None, :]
        return Evaluation(value[:, None], (jacobian,))

    def errors(self, values: np.ndarray) -> Errors:
        """The angle between the direction's fall and the grade's."""
        fall = np.arcsin(np.clip(values[:, 0] - self.drops, -1.0, 1.0))
        return Errors(angle=np.abs(fall + np.arcsin(self.drops)))


class AxisParallel:
    """Two directions parallel (either sense): ``c = n_a x n_b`` (3 rows)."""

    sides = ("a", "b")
    uv_sides = ()
    size = 3
    inequality = False

    def __init__(self, axes_a: npt.ArrayLike, axes_b: npt.ArrayLike) -> None:
        self.count = len(np.asarray(axes_a, dtype=float).reshape(-1, 3))
        self.axes_a = unit_rows(np.asarray(axes_a, dtype=float).reshape(-1, 3), self.count)
        self.axes_b = unit_rows(axes_b, self.count)

    def values(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> np.ndarray:
        (ra, _), (rb, _) = poses
        return np.cross(
            world_directions(ra, self.axes_a, self.count),
            world_directions(rb, self.axes_b, self.count),
        )

    def evaluate(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> Evaluation:
        (ra, _), (rb, _) = poses
        na = world_directions(ra, self.axes_a, self.count)
        nb = world_directions(rb, self.axes_b, self.count)
        jac_a = np.zeros((self.count, 3, 6))
        jac_b = np.zeros((self.count, 3, 6))
        sa, sb = skew(na), skew(nb)
        jac_a[:, :, 3:] = sb @ sa
        jac_b[:, :, 3:] = -sa @ sb
        return Evaluation(np.cross(na, nb), (jac_a, jac_b))

    def errors(self, values: np.ndarray) -> Errors:
        """The angle between the directions, either sense (``|n_a x n_b| = sin``)."""
        return Errors(angle=np.arcsin(np.clip(norms(values), 0.0, 1.0)))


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
        self.points_b = rows(points_b, self.count)
        self.lengths = np.broadcast_to(np.asarray(values, dtype=float), (self.count,))

    def values(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> np.ndarray:
        (ra, ta), (rb, tb) = poses
        d = world_points(ra, ta, self.points_a)[0] - world_points(rb, tb, self.points_b)[0]
        return (np.linalg.norm(d, axis=1) - self.lengths)[:, None]

    def evaluate(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> Evaluation:
        (ra, ta), (rb, tb) = poses
        xa, oa = world_points(ra, ta, self.points_a)
        xb, ob = world_points(rb, tb, self.points_b)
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

    def errors(self, values: np.ndarray) -> Errors:
        """How far the distance is from its value."""
        return Errors(position=np.abs(values[:, 0]))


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
        local, _ = to_frame(rb, tb, world_points(ra, ta, self.points)[0])
        return (self.implicit(local)[0] - self.offset)[:, None]

    def evaluate(self, poses: Sequence[Pose], uv: Sequence[np.ndarray] = ()) -> Evaluation:
        (ra, ta), (rb, tb) = poses
        xa, oa = world_points(ra, ta, self.points)
        local, relative = to_frame(rb, tb, xa)
        value, gradient_local = self.implicit(local)
        _, jac_a, jac_b = implicit_jacobians(rb, gradient_local, relative, oa)
        return Evaluation((value - self.offset)[:, None], (jac_a, jac_b))

    def errors(self, values: np.ndarray) -> Errors:
        """The points' distance off the surface (for ``NoPenetration``, how deep
        inside the margin), where the implicit is a signed distance."""
        c = np.minimum(values[:, 0], 0.0) if self.inequality else values[:, 0]
        return Errors(position=np.abs(c))


class NoPenetration(PointOnSurface):
    """Points of part ``a`` stay outside part ``b``: ``c = I_b(x_a) - margin >= 0``."""

    inequality = True

    def __init__(self, points: npt.ArrayLike, implicit: Implicit, margin: float = 0.0) -> None:
        super().__init__(points, implicit, offset=margin)
