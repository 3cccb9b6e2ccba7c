"""The implicit function of a triangle mesh: signed distance, gradient, closest point.

One ``igl.AABB`` is built per mesh, when the ``MeshImplicit`` is made, and kept.
Distances are negative inside, as libigl returns them. The sign comes from

- angle-weighted pseudonormals at the closest feature (face, edge or vertex) on a
  closed, consistently wound mesh, where they are exact (Baerentzen & Aanaes 2005);
- fast winding numbers (Barill et al. 2018, ``igl.FastWindingNumberBVH``, built once)
  on a mesh with boundary, so that a mesh with a small hole still has a sensible
  inside: a point is inside where the winding number exceeds one half.

Both give the same sign on a closed mesh; the pseudonormal test costs a few
vectorized numpy operations where the winding number costs a tree walk per point.

The tree is built on a copy of the mesh whose edges are at most 5% of its diagonal
(the same surface, split at edge midpoints): long thin triangles, common in CAD
exports, make loose boxes and slow queries.
"""

from typing import NamedTuple

import igl
import numpy as np
import numpy.typing as npt
import trimesh

from energies.tolerances import ALONG_NORMAL, BARYCENTRIC, MERGE_DISTANCE, ON_SURFACE

_MAX_EDGE = 0.05  # of the diagonal, for the tree


def merge_digits(size: float) -> int:
    """Decimal digits to which vertices of a mesh ``size`` across are merged: trimesh's
    8 (an absolute 1e-8), or more for a mesh small enough that 1e-8 would collapse
    it, so that vertices merge only within 1e-8 of its size."""
    return max(8, int(np.ceil(-np.log10(MERGE_DISTANCE * size))))


_ROUNDED = 2.0**62  # beyond this a coordinate rounded to an integer leaves int64


def merge_close_vertices(mesh: trimesh.Trimesh, size: float) -> None:
    """Merge in place the vertices of ``mesh`` that lie within ``merge_digits(size)``
    decimals of each other, by trimesh's ``merge_vertices``.

    trimesh rounds each coordinate times ``10**digits`` to a 64-bit integer. Far from
    the origin for its size, or very large, a mesh would overflow it and collapse to a
    vertex or two; it is then merged about its centre, to as many digits as fit there
    (still far finer than its size).
    """
    vertices = np.asarray(mesh.vertices)
    digits = merge_digits(size)
    if not len(vertices) or np.abs(vertices).max() * 10.0**digits < _ROUNDED:
        mesh.merge_vertices(digits_vertex=digits)
        return
    centre = (vertices.min(axis=0) + vertices.max(axis=0)) / 2.0
    reach = float(np.abs(vertices - centre).max()) or 1.0
    mesh.apply_translation(-centre)
    mesh.merge_vertices(digits_vertex=min(digits, int(np.floor(np.log10(_ROUNDED / reach)))))
    mesh.apply_translation(centre)


class MeshQuery(NamedTuple):
    """Answers of a mesh for ``m`` query points, all in the mesh's frame."""

    value: np.ndarray  # (m,) signed distance, negative inside
    gradient: np.ndarray  # (m, 3) unit gradient of the signed distance
    closest: np.ndarray  # (m, 3) closest point on the mesh
    face: np.ndarray  # (m,) index of the closest face of the split copy the tree holds
    normal: np.ndarray  # (m, 3) outward unit normal of the closest face


class MeshImplicit:
    """Signed distance to a triangle mesh, queried many times against one tree.

    Parameters
    ----------
    mesh : trimesh.Trimesh, in its own (part) frame; it is not modified.
    """

    def __init__(self, mesh: trimesh.Trimesh) -> None:
        if len(mesh.faces) == 0:
            raise ValueError("the mesh has no faces")
        self.scale = float(np.linalg.norm(np.ptp(mesh.vertices, axis=0))) or 1.0
        vertices, faces = trimesh.remesh.subdivide_to_size(
            mesh.vertices, mesh.faces, max_edge=_MAX_EDGE * self.scale
        )
        split = trimesh.Trimesh(vertices, faces, process=False)
        merge_close_vertices(split, self.scale)  # the new midpoints
        self.vertices = np.ascontiguousarray(split.vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(split.faces, dtype=np.int64)
        self.tree = igl.AABB()
        self.tree.init(self.vertices, self.faces)
        self.face_normals = _face_normals(self.vertices, self.faces)
        self.closed = bool(split.is_watertight and split.is_winding_consistent)
        if self.closed:
            self.vertex_normals = igl.per_vertex_normals(
                self.vertices, self.faces, igl.PER_VERTEX_NORMALS_WEIGHTING_TYPE_ANGLE
            )
            edge_normals, _, self.edge_of_corner = igl.per_edge_normals(
                self.vertices, self.faces, igl.PER_EDGE_NORMALS_WEIGHTING_TYPE_UNIFORM
            )
            self.edge_normals = edge_normals
        else:
            self.winding = igl.FastWindingNumberBVH()
            self.winding.init(self.vertices, self.faces)

    def query(self, points: npt.ArrayLike) -> MeshQuery:
        """Signed distance and closest feature of points ``(m, 3)`` in the mesh frame."""
        points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        squared, face, closest = self.tree.squared_distance(self.vertices, self.faces, points)
        offset = points - closest
        distance = np.sqrt(squared)
        normal = self.face_normals[face]
        if self.closed:
            along_normal = np.einsum("ij,ij->i", offset, normal)
            inside = along_normal < 0
            off_face = np.abs(along_normal) < (1.0 - ALONG_NORMAL) * distance
            if off_face.any():
                pseudonormal = self._pseudonormal(closest[off_face], face[off_face])
                inside[off_face] = np.einsum("ij,ij->i", offset[off_face], pseudonormal) < 0
        else:
            inside = self.winding.winding_number(points) > 0.5
        sign = np.where(inside, -1.0, 1.0)
        on_surface = distance <= ON_SURFACE * self.scale
        safe = np.where(on_surface, 1.0, distance)
        gradient = np.where(on_surface[:, None], normal, sign[:, None] * offset / safe[:, None])
        return MeshQuery(sign * distance, gradient, closest, face, normal)

    def implicit(self, points: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """``(value (m,), gradient (m, 3))`` of the signed distance, as surfaces give it."""
        q = self.query(points)
        return q.value, q.gradient

    def side_implicit(self, points: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Distance signed by the side of the closest face, with its gradient.

        Not a signed distance: the sign is that of the offset along the closest face's
        normal, which can flip near edges. For energies of squared distances (``fit``)
        it serves as well, since a residual and its Jacobian change sign together, and
        it costs the tree query alone, with no pseudonormal or winding number.
        """
        points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        squared, face, closest = self.tree.squared_distance(self.vertices, self.faces, points)
        offset = points - closest
        distance = np.sqrt(squared)
        normal = self.face_normals[face]
        sign = np.where(np.einsum("ij,ij->i", offset, normal) < 0, -1.0, 1.0)
        on_surface = distance <= ON_SURFACE * self.scale
        safe = np.where(on_surface, 1.0, distance)
        gradient = np.where(on_surface[:, None], normal, sign[:, None] * offset / safe[:, None])
        return sign * distance, gradient

    def _pseudonormal(self, closest, face):
        """Angle-weighted pseudonormal of the face, edge or vertex that holds each point.

        Called only for points whose offset from the closest point is not along the
        closest face's normal: those in an edge's or a vertex's region.
        """
        corners = self.vertices[self.faces[face]]
        bary = _barycentric(closest, corners)
        near_zero = bary < BARYCENTRIC
        zeros = near_zero.sum(axis=1)
        normal = self.face_normals[face].copy()
        on_edge = zeros == 1
        if on_edge.any():
            corner = np.argmax(near_zero[on_edge], axis=1)
            edge = self.edge_of_corner[face[on_edge] + corner * len(self.faces)]
            normal[on_edge] = self.edge_normals[edge]
        on_vertex = zeros >= 2
        if on_vertex.any():
            corner = np.argmax(bary[on_vertex], axis=1)
            normal[on_vertex] = self.vertex_normals[self.faces[face[on_vertex], corner]]
        return normal


def _face_normals(vertices, faces):
    corners = vertices[faces]
    n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(length > 0, length, 1.0)


def _barycentric(points, corners):
    """Barycentric coordinates ``(m, 3)`` of points ``(m, 3)`` in triangles ``(m, 3, 3)``."""
    e0 = corners[:, 1] - corners[:, 0]
    e1 = corners[:, 2] - corners[:, 0]
    d = points - corners[:, 0]
    d00 = np.einsum("ij,ij->i", e0, e0)
    d01 = np.einsum("ij,ij->i", e0, e1)
    d11 = np.einsum("ij,ij->i", e1, e1)
    d20 = np.einsum("ij,ij->i", d, e0)
    d21 = np.einsum("ij,ij->i", d, e1)
    det = d00 * d11 - d01 * d01
    det = np.where(det > 0, det, 1.0)
    b1 = (d11 * d20 - d01 * d21) / det
    b2 = (d00 * d21 - d01 * d20) / det
    return np.stack([1.0 - b1 - b2, b1, b2], axis=1)


class PointsImplicit:
    """Distance to a point cloud, as the plane of the nearest point gives it.

    A query's value is ``n_j . (x - q_j)`` for the nearest cloud point ``q_j`` (one
    ``scipy.spatial.cKDTree``, built once) and its unit normal ``n_j``, the gradient
    ``n_j``: the point-to-plane distance of ICP; beyond the cloud's ``spacing`` from
    every point, the distance to the nearest point less the spacing where that is
    larger. Normals are given or estimated, each
    the direction of least spread of its ``NEIGHBOURS`` nearest points; their sign is
    arbitrary, which squared residuals do not see. Not a signed distance: there is no
    inside. ``spacing`` is the median distance between neighbouring points. It serves
    the same energies as ``MeshImplicit.side_implicit``.

    Parameters
    ----------
    points : ``(n, 3)`` in the cloud's frame, at least ``NEIGHBOURS`` of them
    normals : ``(n, 3)`` or ``None``
    """

    NEIGHBOURS = 12

    def __init__(self, points: npt.ArrayLike, normals: npt.ArrayLike | None = None) -> None:
        from scipy.spatial import cKDTree

        self.points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        if len(self.points) < self.NEIGHBOURS:
            raise ValueError(f"a point cloud needs at least {self.NEIGHBOURS} points")
        self.scale = float(np.linalg.norm(np.ptp(self.points, axis=0)))
        if not self.scale > 0:
            raise ValueError("the points of the cloud all lie in one place")
        self.tree = cKDTree(self.points)
        self.spacing = float(np.median(self.tree.query(self.points, k=2)[0][:, 1]))
        if normals is None:
            self.normals = self._estimated_normals()
        else:
            normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
            length = np.linalg.norm(normals, axis=1, keepdims=True)
            given = np.isfinite(length) & (length > 0)
            self.normals = np.where(given, normals / np.where(given, length, 1.0), 0.0)
            if not given.all():
                self.normals[~given[:, 0]] = self._estimated_normals()[~given[:, 0]]

    def _estimated_normals(self):
        _, near = self.tree.query(self.points, k=self.NEIGHBOURS)
        neighbours = self.points[near]
        centred = neighbours - neighbours.mean(axis=1, keepdims=True)
        _, vectors = np.linalg.eigh(np.einsum("kni,knj->kij", centred, centred))
        return vectors[:, :, 0]

    def side_implicit(self, points: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """``(value (m,), gradient (m, 3))``: the distance to the nearest point's plane, or,
        where larger, the distance to the nearest point less ``spacing`` (so that a
        point far out along that plane, off the cloud, is far)."""
        points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        distance, nearest = self.tree.query(points)
        normal = self.normals[nearest]
        offset = points - self.points[nearest]
        along = np.einsum("ij,ij->i", offset, normal)
        sign = np.where(along < 0, -1.0, 1.0)
        beyond = distance - self.spacing > np.abs(along)
        safe = np.where(distance > 0, distance, 1.0)[:, None]
        value = np.where(beyond, sign * (distance - self.spacing), along)
        gradient = np.where(beyond[:, None], sign[:, None] * offset / safe, normal)
        return value, gradient
