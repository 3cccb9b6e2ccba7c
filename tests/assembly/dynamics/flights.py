"""Particle problems that the spacetime tests share."""

import numpy as np

from assembly.dynamics.particle import Particle

G = (0.0, 0.0, -9.81)


def rest_to_rest(n, **extra):
    """From rest at (0, 0, 0) to rest at (1, 0, 0) in one second, under gravity."""
    return Particle(
        samples=n,
        gravity=G,
        positions=[(0.0, (0, 0, 0)), (1.0, (1, 0, 0))],
        velocities=[(0.0, (0, 0, 0)), (1.0, (0, 0, 0))],
        **extra,
    )


def many_spheres(samples, centers, radii):
    """``rest_to_rest`` above the floor z = 0 and outside the spheres."""
    return rest_to_rest(
        samples,
        planes=[(np.zeros(3), np.array([0.0, 0.0, 1.0]))],
        spheres=[(np.asarray(c, float), float(r)) for c, r in zip(centers, radii, strict=True)],
    )


def round_the_sphere(samples):
    """The flight of ``meshes/flight_obstacles.toml``: on the floor, round a sphere."""
    return many_spheres(samples, [(0.5, 0.0, 0.1)], [0.3])
