"""Contact terms: two surfaces that touch, and a flat face seated on a plane, both with
their normals opposed (``energies.terms`` describes what a term is)."""

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from energies.frames import (
    implicit_jacobians,
    norms,
    opposed_angle,
    to_frame,
    world_directions,
    world_points,
)
from energies.implicit import MeshImplicit
from energies.rotations import direction_jacobian, point_jacobian
from energies.surfaces import Plane, Surface
from energies.terms import Errors, Evaluation, Pose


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
        pa = world_points(ra, ta, sample_a.point)[0]
        na = world_directions(ra, sample_a.normal, m)
        if isinstance(self.surface_b, MeshImplicit):
            local, _ = to_frame(rb, tb, pa)
            query = self.surface_b.query(local)
            nb = world_directions(rb, query.normal, m)
            return np.concatenate([query.value[:, None], s * (na + nb)], axis=1)
        sample_b = self.surface_b.evaluate(uv[1])
        pb = world_points(rb, tb, sample_b.point)[0]
        nb = world_directions(rb, sample_b.normal, m)
        return np.concatenate([pa - pb, s * (na + nb)], axis=1)

    def evaluate(self, poses: Sequence[Pose], uv: Sequence[np.ndarray]) -> Evaluation:
        (ra, ta), (rb, tb) = poses
        m, s = self.count, self.normal_scale
        sample_a = self.surface_a.evaluate(uv[0])
        pa, oa = world_points(ra, ta, sample_a.point)
        na = world_directions(ra, sample_a.normal, m)
        pa_uv = np.einsum("...ij,...jk->...ik", ra, sample_a.point_uv)
        na_uv = np.einsum("...ij,...jk->...ik", ra, sample_a.normal_uv)
        if isinstance(self.surface_b, MeshImplicit):
            return self._on_mesh(self.surface_b, rb, tb, pa, oa, na, pa_uv, na_uv)
        sample_b = self.surface_b.evaluate(uv[1])
        pb, ob = world_points(rb, tb, sample_b.point)
        nb = world_directions(rb, sample_b.normal, m)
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
        local, relative = to_frame(rb, tb, pa)
        query = mesh.query(local)
        gradient, jac_a_distance, jac_b_distance = implicit_jacobians(
            rb, query.gradient, relative, oa
        )
        nb = world_directions(rb, query.normal, m)
        values = np.concatenate([query.value[:, None], s * (na + nb)], axis=1)
        jac_a = np.concatenate([jac_a_distance, s * direction_jacobian(na)], axis=1)
        jac_b = np.concatenate([jac_b_distance, s * direction_jacobian(nb)], axis=1)
        uv_a = np.concatenate([gradient[:, None, :] @ pa_uv, s * na_uv], axis=1)
        return Evaluation(values, (jac_a, jac_b), (uv_a,))

    def errors(self, values: np.ndarray) -> Errors:
        """The gap between the contact points and the angle of the normals' opposition."""
        angle = opposed_angle(values[:, -3:], self.normal_scale)
        if self.on_mesh:
            return Errors(np.abs(values[:, 0]), angle)
        return Errors(norms(values[:, :3]), angle, values[:, :3])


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
        origin, origin_offset = world_points(ra, ta, self.plane.origin)
        na = world_directions(ra, self.plane.axis, m)
        offsets = np.einsum("mij,mkj->mki", rb, self.points)
        samples = offsets + np.broadcast_to(tb, (m, 3))[:, None, :]
        nb = world_directions(rb, self.normals, m)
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

    def errors(self, values: np.ndarray) -> Errors:
        """The largest height of a face sample off the plane, and the angle of the
        normals' opposition."""
        heights = np.abs(values[:, :-3]) / self.sample_scale
        return Errors(heights.max(axis=1), opposed_angle(values[:, -3:], self.normal_scale))
