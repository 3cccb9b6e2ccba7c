"""Rigid parts: a mesh in part coordinates, named features and a pose."""

import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from energies.implicit import MeshImplicit
from energies.rotations import pose_from_matrix
from energies.surfaces import unit


@dataclass(frozen=True)
class Port:
    """A connection frame in part coordinates.

    ``origin (3,)``; ``axis (3,)`` unit, pointing out of the part; ``up (3,)`` unit and
    perpendicular to ``axis``, or ``None`` where the port has no twist reference.
    """

    origin: np.ndarray
    axis: np.ndarray
    up: np.ndarray | None = None

    @classmethod
    def make(cls, origin, axis, up=None):
        origin = np.asarray(origin, dtype=float).reshape(3)
        axis = unit(axis, "axis")
        if up is not None:
            up = np.asarray(up, dtype=float).reshape(3)
            up = up - (up @ axis) * axis
            up = unit(up, "up (its part perpendicular to the axis)")
        return cls(origin, axis, up)


@dataclass
class Part:
    """A rigid part.

    Attributes
    ----------
    name : str
    mesh : trimesh.Trimesh in part coordinates; never moved, the pose is separate.
    world_from_part : (4, 4) float, the initial pose.
    fixed : bool, a fixed part never moves and has no unknowns.
    ports, points, surfaces : named features in part coordinates. ``surfaces`` holds
        parametric surfaces of ``energies.surfaces``; the whole mesh surface is always
        available as ``"mesh"`` (its implicit function, built once).
    """

    name: str
    mesh: trimesh.Trimesh
    world_from_part: np.ndarray = field(default_factory=lambda: np.eye(4))
    fixed: bool = False
    ports: dict = field(default_factory=dict)
    points: dict = field(default_factory=dict)
    surfaces: dict = field(default_factory=dict)

    def __post_init__(self):
        self.world_from_part = np.asarray(self.world_from_part, dtype=float)
        pose_from_matrix(self.world_from_part)

    @classmethod
    def from_file(cls, name, path, **kwargs):
        """Load the mesh of a file as one mesh (a multi-body file is concatenated)."""
        mesh = load_mesh(path)
        return cls(name=name, mesh=mesh, **kwargs)

    @functools.cached_property
    def implicit(self):
        """The mesh's signed distance function, its tree built on first use only."""
        return MeshImplicit(self.mesh)

    @functools.cached_property
    def size(self):
        """Length of the mesh's bounding box diagonal, in the mesh's units."""
        return float(np.linalg.norm(np.ptp(self.mesh.vertices, axis=0))) or 1.0

    def surface(self, name):
        """A named surface; ``"mesh"`` is the mesh's implicit function."""
        if name == "mesh" and "mesh" not in self.surfaces:
            return self.implicit
        return self.surfaces[name]

    def point(self, name):
        """A named point or port origin, ``(3,)`` in part coordinates."""
        if name in self.points:
            return np.asarray(self.points[name], dtype=float)
        return self.ports[name].origin

    def feature_names(self):
        return sorted({*self.ports, *self.points, *self.surfaces, "mesh"})


def load_mesh(path):
    """A triangle mesh from any format trimesh reads; raises ValueError when it has no faces."""
    mesh = trimesh.load(Path(path), force="mesh", process=True)
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError("the file holds no triangles")
    return mesh
