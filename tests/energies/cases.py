"""Satisfied configurations of every registered energy, built from a random generator.

Each builder returns ``(term, poses, uv)``: a term whose constraints hold at the given
poses (one ``(R (m, 3, 3), t (m, 3))`` pair per side) and surface parameters.
"""

import functools

import numpy as np
import trimesh

from energies.contacts import FaceOnPlane, SurfaceContact
from energies.implicit import MeshImplicit
from energies.rotations import exp
from energies.surfaces import Cone, Cylinder, Plane, Sphere, Torus
from energies.terms import (
    AxisParallel,
    Distance,
    Mate,
    NoPenetration,
    PointOnSurface,
    PointToFixed,
    PointToPoint,
    Slope,
)


@functools.cache
def sphere_mesh():
    return MeshImplicit(trimesh.creation.icosphere(subdivisions=3, radius=1.0))


@functools.cache
def box_mesh():
    return MeshImplicit(trimesh.creation.box(extents=(2.0, 2.0, 2.0)))


def random_poses(rng, count):
    rotations = exp(rng.normal(size=(count, 3)) * 1.5)
    return rotations, rng.normal(size=(count, 3))


def random_units(rng, count):
    v = rng.normal(size=(count, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def to_part(pose, points_world):
    rotation, translation = pose
    return np.einsum("mji,mj->mi", rotation, points_world - translation)


def to_world(pose, points_part):
    rotation, translation = pose
    return np.einsum("mij,mj->mi", rotation, points_part) + translation


def rotate(pose, directions_part):
    return np.einsum("mij,mj->mi", pose[0], directions_part)


def unrotate(pose, directions_world):
    return np.einsum("mji,mj->mi", pose[0], directions_world)


def point_to_fixed(rng, m=4):
    a = random_poses(rng, m)
    points = rng.normal(size=(m, 3))
    return PointToFixed(points, to_world(a, points)), [a], []


def point_to_point(rng, m=4):
    a, b = random_poses(rng, m), random_poses(rng, m)
    points_a = rng.normal(size=(m, 3))
    return PointToPoint(points_a, to_part(b, to_world(a, points_a))), [a, b], []


def _mate_frames(rng, m):
    a, b = random_poses(rng, m), random_poses(rng, m)
    origins_a, axes_a = rng.normal(size=(m, 3)), random_units(rng, m)
    origins_b = to_part(b, to_world(a, origins_a))
    axes_b = unrotate(b, -rotate(a, axes_a))
    return a, b, origins_a, axes_a, origins_b, axes_b


def mate(rng, m=4):
    a, b, origins_a, axes_a, origins_b, axes_b = _mate_frames(rng, m)
    return Mate(origins_a, axes_a, origins_b, axes_b), [a, b], []


def mate_twist(rng, m=4):
    a, b, origins_a, axes_a, origins_b, axes_b = _mate_frames(rng, m)
    ups_a = np.cross(axes_a, random_units(rng, m))
    ups_a /= np.linalg.norm(ups_a, axis=1, keepdims=True)
    twists = rng.uniform(-np.pi, np.pi, size=m)
    c, s = np.cos(twists)[:, None], np.sin(twists)[:, None]
    ups_b_world = rotate(a, c * ups_a + s * np.cross(axes_a, ups_a))
    term = Mate(origins_a, axes_a, origins_b, axes_b, ups_a, unrotate(b, ups_b_world), twists)
    return term, [a, b], []


def mate_gap(rng, m=4):
    a, b = random_poses(rng, m), random_poses(rng, m)
    origins_a, axes_a = rng.normal(size=(m, 3)), random_units(rng, m)
    gaps = rng.uniform(0.0, 3.0, size=m)
    origins_b = to_part(b, to_world(a, origins_a + gaps[:, None] * axes_a))
    axes_b = unrotate(b, -rotate(a, axes_a))
    return Mate(origins_a, axes_a, origins_b, axes_b, gaps=gaps), [a, b], []


def slope(rng, m=4):
    a = random_poses(rng, m)
    normals = random_units(rng, m)
    grades = rng.uniform(0.0, 0.2, size=m)
    across = np.cross(normals, random_units(rng, m))
    across /= np.linalg.norm(across, axis=1, keepdims=True)
    drop = np.arctan(grades)[:, None]
    falling = np.cos(drop) * across - np.sin(drop) * normals  # downhill at atan(grade)
    return Slope(unrotate(a, falling), grades, normals), [a], []


def axis_parallel(rng, m=4):
    a, b = random_poses(rng, m), random_poses(rng, m)
    axes_a = random_units(rng, m)
    sense = rng.choice([-1.0, 1.0], size=(m, 1))
    return AxisParallel(axes_a, unrotate(b, sense * rotate(a, axes_a))), [a, b], []


def distance(rng, m=4):
    a, b = random_poses(rng, m), random_poses(rng, m)
    points_a, points_b = rng.normal(size=(m, 3)), rng.normal(size=(m, 3))
    values = np.linalg.norm(to_world(a, points_a) - to_world(b, points_b), axis=1)
    return Distance(points_a, points_b, values), [a, b], []


def _on_implicit(rng, cls, implicit, surface_points, m):
    """Points of ``a`` placed on surface points given in ``b``'s frame."""
    a, b = random_poses(rng, m), random_poses(rng, m)
    return cls(to_part(a, to_world(b, surface_points)), implicit), [a, b], []


def point_on_surface(rng, m=4):
    torus = Torus([0.1, 0.2, 0.0], [0.0, 1.0, 1.0], 1.0, 0.3)
    uv = rng.uniform(-3.0, 3.0, size=(m, 2))
    return _on_implicit(rng, PointOnSurface, torus.implicit, torus.evaluate(uv).point, m)


def fit(rng, m=16):
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    return _on_implicit(rng, PointOnSurface, sphere_mesh().implicit, mesh.sample(m, seed=rng), m)


def no_penetration(rng, m=16):
    outside = random_units(rng, m) * rng.uniform(1.2, 1.6, size=(m, 1))
    return _on_implicit(rng, NoPenetration, sphere_mesh().implicit, outside, m)


def _seat(surface_b, uv_b, point_a_world, normal_a_world, tangent_a_world):
    """Pose of ``b`` putting its surface point at uv_b onto a's point, normals opposed."""
    sample = surface_b.evaluate(uv_b)
    normal_b = sample.normal[0]
    tangent_b = sample.point_uv[0, :, 0] - (sample.point_uv[0, :, 0] @ normal_b) * normal_b
    tangent_b /= np.linalg.norm(tangent_b)
    local = np.stack([tangent_b, np.cross(normal_b, tangent_b), normal_b], axis=1)
    target = -normal_a_world
    world = np.stack([tangent_a_world, np.cross(target, tangent_a_world), target], axis=1)
    rotation = world @ local.T
    return rotation, point_a_world - rotation @ sample.point[0]


def _contact(rng, surface_a, surface_b, uv_a, uv_b):
    ra, ta = random_poses(rng, 1)
    sample = surface_a.evaluate(uv_a)
    point = ra[0] @ sample.point[0] + ta[0]
    normal = ra[0] @ sample.normal[0]
    tangent = np.cross(normal, random_units(rng, 1)[0])
    tangent /= np.linalg.norm(tangent)
    rb, tb = _seat(surface_b, uv_b, point, normal, tangent)
    return [(ra, ta), (rb[None], tb[None])]


def surface_contact(rng, m=1):
    surface_a = rng.choice(
        [
            Sphere([0.1, 0.0, 0.2], 0.7),
            Cylinder([0.0, 0.3, 0.0], [1.0, 0.0, 1.0], 0.4),
            Cone([0.0, 0.0, -0.5], [0.0, 1.0, 0.0], 0.5),
        ]
    )
    surface_b = rng.choice(
        [Plane([0.0, 0.0, 1.0], [0.3, 0.1, 1.0]), Torus([0, 0, 0], [0, 0, 1], 1.0, 0.4)]
    )
    uv_a = np.array([[rng.uniform(-3, 3), rng.uniform(0.3, 1.0)]])
    uv_b = np.array([[rng.uniform(-3, 3), rng.uniform(-1.0, 1.0)]])
    poses = _contact(rng, surface_a, surface_b, uv_a, uv_b)
    return (
        SurfaceContact(surface_a, surface_b, normal_weight=rng.uniform(0.5, 2.0)),
        poses,
        [uv_a, uv_b],
    )


def surface_contact_mesh(rng, m=1):
    sphere = Sphere([0.0, 0.0, 0.0], 0.5)
    uv_a = np.array([[rng.uniform(-3, 3), rng.uniform(-1.0, 1.0)]])
    flat = Plane([0.0, 0.0, 1.0], [0.0, 0.0, 1.0])
    uv_b = rng.uniform(-0.6, 0.6, size=(1, 2))
    poses = _contact(rng, sphere, flat, uv_a, uv_b)
    return SurfaceContact(sphere, box_mesh(), normal_weight=1.0), poses, [uv_a]


def surface_contact_face(rng, m=3):
    """Flat faces of ``b`` (samples and normal in its frame) seated on planes of ``a``."""
    plane = Plane(rng.normal(size=3), rng.normal(size=3))
    ra, ta = random_poses(rng, m)
    rb, _ = random_poses(rng, m)
    normal_b = random_units(rng, m)
    tangent = np.cross(normal_b, random_units(rng, m))
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    frames = np.stack([tangent, np.cross(normal_b, tangent), normal_b], axis=2)
    points = np.einsum(
        "mij,mkj->mki",
        frames,
        np.concatenate(
            [rng.uniform(-1, 1, size=(m, 5, 2)), np.full((m, 5, 1), rng.uniform(-1, 1))], axis=2
        ),
    )
    # turn b so that its normal opposes a's, then shift it so that its face lies on the plane
    normal_a = rotate((ra, ta), np.broadcast_to(plane.axis, (m, 3)))
    turn = np.stack(
        [_turn(n, -na) for n, na in zip(rotate((rb, None), normal_b), normal_a, strict=True)]
    )
    rb = turn @ rb
    on_plane = to_world((ra, ta), np.broadcast_to(plane.origin, (m, 3)))
    first = np.einsum("mij,mj->mi", rb, points[:, 0])
    tb = on_plane - first + rng.normal(size=(m, 1)) * np.cross(normal_a, random_units(rng, m))
    term = FaceOnPlane(plane, points, normal_b, normal_weight=rng.uniform(0.5, 2.0))
    return term, [(ra, ta), (rb, tb)], []


def _turn(a, b):
    """The rotation ``(3, 3)`` of least angle taking unit ``a`` to unit ``b`` (not ``-a``)."""
    axis = np.cross(a, b)
    sine = np.linalg.norm(axis)
    return exp(axis / sine * np.arctan2(sine, float(a @ b)))


CASES = {
    "point_to_fixed": [point_to_fixed],
    "point_to_point": [point_to_point],
    "mate": [mate, mate_twist, mate_gap],
    "point_on_surface": [point_on_surface],
    "surface_contact": [surface_contact, surface_contact_mesh, surface_contact_face],
    "fit": [fit],
    "no_penetration": [no_penetration],
    "axis_parallel": [axis_parallel],
    "distance": [distance],
    "slope": [slope],
}
