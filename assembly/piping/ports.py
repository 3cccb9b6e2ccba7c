"""Automatic ports: the pipe ends of a mesh, found from its geometry.

A pipe end is either a flat annular end face of a closed mesh (a planar facet bounded
by two concentric circles, with the part's material behind it on both circles) or an
open boundary loop of an open mesh (concentric loops in one plane count as one end).
A circle fitted to each end gives the port: origin at its centre, axis out of the
part, radius of the outer circle. The ``up`` vector is the part's x axis (y where x is
nearly along the axis) made perpendicular to the axis.
"""

from typing import NamedTuple

import numpy as np
import trimesh

from assembly.core.part import Port
from energies.tolerances import END_FACE_BEHIND, END_PLANE_COSINE, ROUND_RADIUS_FLOOR

ROUNDNESS = 0.02  # largest RMS deviation from the fitted circle, relative to its radius


class FoundPort(NamedTuple):
    port: Port
    radius: float


def fit_circle(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
    """``(centre (3,), normal (3,), radius, rms)`` of a circle through 3D points."""
    centroid = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centroid)
    e1, e2, normal = vt
    u, v = (points - centroid) @ e1, (points - centroid) @ e2
    design = np.stack([2 * u, 2 * v, np.ones_like(u)], axis=1)
    (a, b, c), *_ = np.linalg.lstsq(design, u**2 + v**2, rcond=None)
    radius = float(np.sqrt(max(c + a * a + b * b, 0.0)))
    rms = float(np.sqrt(np.mean((np.hypot(u - a, v - b) - radius) ** 2)))
    return centroid + a * e1 + b * e2, normal, radius, rms


def _loops(edges):
    """Vertex index sets of the closed loops formed by boundary edges."""
    return [
        np.unique(edges[np.isin(edges[:, 0], component)].ravel())
        for component in trimesh.graph.connected_components(edges, min_len=3)
    ]


def _up(axis):
    reference = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    up = reference - (reference @ axis) * axis
    return up / np.linalg.norm(up)


def _annulus(mesh, vertices_of_loops, plane_normal):
    """Centre, radius of the outer circle, or None when the loops are not two concentric circles."""
    circles = [fit_circle(mesh.vertices[loop]) for loop in vertices_of_loops]
    if any(c[3] > ROUNDNESS * max(c[2], ROUND_RADIUS_FLOOR) for c in circles):
        return None
    centres = np.array([c[0] for c in circles])
    radii = np.array([c[2] for c in circles])
    if np.linalg.norm(centres - centres.mean(axis=0), axis=1).max() > ROUNDNESS * radii.max():
        return None
    if any(abs(c[1] @ plane_normal) < 1 - END_PLANE_COSINE for c in circles):
        return None
    return centres[np.argmax(radii)], float(radii.max())


def _end_faces(mesh):
    """Ports of the flat annular end faces of a closed mesh."""
    found = []
    adjacency = mesh.face_adjacency
    for facet, normal, boundary in zip(
        mesh.facets, mesh.facets_normal, mesh.facets_boundary, strict=True
    ):
        loops = _loops(boundary)
        if len(loops) != 2:
            continue
        circle = _annulus(mesh, loops, normal)
        if circle is None:
            continue
        centre, radius = circle
        inside = np.isin(adjacency, facet)
        across = inside[:, 0] ^ inside[:, 1]
        neighbours = np.where(inside[across, 0], adjacency[across, 1], adjacency[across, 0])
        behind = (mesh.triangles_center[neighbours] - centre) @ normal
        if np.all(behind < END_FACE_BEHIND * radius):
            found.append((centre, normal, radius))
    return found


def _open_ends(mesh):
    """Ports of the open boundary loops of a mesh, concentric loops merged."""
    edges = mesh.edges_sorted
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = unique[counts == 1]
    circles = []
    for loop in _loops(boundary):
        centre, normal, radius, rms = fit_circle(mesh.vertices[loop])
        if rms <= ROUNDNESS * radius:
            circles.append([centre, normal, radius])
    merged = []
    for centre, normal, radius in sorted(circles, key=lambda c: -c[2]):
        if any(
            np.linalg.norm(centre - m[0]) < ROUNDNESS * m[2] and abs(normal @ m[1]) > 0.999
            for m in merged
        ):
            continue
        outward = normal if (mesh.vertices.mean(axis=0) - centre) @ normal < 0 else -normal
        merged.append([centre, outward, radius])
    return merged


def find_ports(mesh: trimesh.Trimesh) -> dict[str, FoundPort]:
    """``{"end0": FoundPort, ...}`` of the pipe ends of a mesh, in a deterministic order."""
    ends = _end_faces(mesh) if mesh.is_watertight else _open_ends(mesh)
    ends = sorted(ends, key=lambda e: tuple(np.round(np.r_[e[0], e[1]], 6)))
    return {
        f"end{i}": FoundPort(Port.make(centre, axis, _up(axis)), radius)
        for i, (centre, axis, radius) in enumerate(ends)
    }
