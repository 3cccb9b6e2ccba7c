"""A moving part's mass properties, from its mesh at a uniform density.

Units: millimetres, kilograms, seconds. ``DENSITY`` is steel's, 7,850 kg/m^3.
"""

from dataclasses import dataclass

import numpy as np
import trimesh

DENSITY = 7850e-9  # kg/mm^3: steel
SURFACE_SAMPLES = 96  # points of a part's surface that keep clear of the parts in place


@dataclass(frozen=True)
class Body:
    """Mass ``(kg)``, centre of mass ``com (3,)`` and inertia about it ``inertia (3, 3)``
    (kg mm^2), both in part coordinates; ``length`` (mm) the length scale of the effort
    (the mesh's bounding-box diagonal: a torque over it is a force); ``samples (K, 3)``
    points of the surface, part coordinates."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray
    length: float
    samples: np.ndarray


def body_of(
    mesh: trimesh.Trimesh, density: float = DENSITY, samples: int = SURFACE_SAMPLES, seed: int = 0
) -> Body:
    """The ``Body`` of a closed mesh (a mesh that is not closed is taken as its convex
    hull for the mass properties)."""
    solid = mesh if mesh.is_volume else mesh.convex_hull
    properties = trimesh.triangles.mass_properties(
        solid.triangles, density=density, skip_inertia=False
    )
    points, _ = trimesh.sample.sample_surface(mesh, samples, seed=seed)
    return Body(
        float(properties["mass"]),
        np.asarray(properties["center_mass"], dtype=float),
        np.asarray(properties["inertia"], dtype=float),
        float(np.linalg.norm(np.ptp(mesh.vertices, axis=0))) or 1.0,
        np.asarray(points, dtype=float),
    )
