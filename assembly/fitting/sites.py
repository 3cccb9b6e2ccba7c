"""Synthetic site scans: existing flanged nozzles as a laser scanner sees them.

A site holds two nozzles (the shipped weld-neck flange, ``meshes/flange_weld_neck.stl``,
each on a pipe neck running back from its weld end), a floor and clutter (boxes). A
scanner at one place sees only what faces it and is nearest along each line of sight:
the surfaces are sampled densely and binned by direction from the scanner, and each bin
keeps its nearest sample (a depth buffer). Each point then gets Gaussian noise, and a
share of outliers is spread evenly over the scene's box. Lengths are millimetres.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

FLANGE = Path(__file__).resolve().parents[2] / "meshes" / "flange_weld_neck.stl"
NECK_RADIUS = 30.15  # mm, the flange's weld end: a 2 inch pipe's outside radius
NECK_LENGTH = 300.0  # mm of pipe behind each flange
WELD_END = 62.0  # mm, the flange's weld end along its axis (part frame)
ANGLE_STEP = np.radians(0.08)  # the scanner's angular resolution
DENSITY = 0.02  # surface samples per square millimetre before the depth buffer


@dataclass(frozen=True)
class Site:
    """A site's scan ``points (n, 3)``, the ``scanner (3,)`` it was seen from, and the
    truth: each flange's ``world_from_part (4, 4)`` and its face (``centres (2, 3)``,
    outward ``normals (2, 3)``)."""

    points: np.ndarray
    scanner: np.ndarray
    flanges: list[np.ndarray]
    centres: np.ndarray
    normals: np.ndarray


def flange_pose(centre: np.ndarray, normal: np.ndarray, spin: float) -> np.ndarray:
    """``world_from_part (4, 4)`` of a flange whose face is at ``centre`` facing
    ``normal`` (the part's face axis is its -z), turned ``spin`` radians about it."""
    normal = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    turn, _ = Rotation.align_vectors([normal], [[0.0, 0.0, -1.0]])
    pose = np.eye(4)
    pose[:3, :3] = (Rotation.from_rotvec(spin * normal) * turn).as_matrix()
    pose[:3, 3] = centre
    return pose


def face_error(
    world_from_part: np.ndarray, centre: np.ndarray, normal: np.ndarray
) -> tuple[float, float]:
    """``(mm, degrees)``: how far a flange placed at ``world_from_part (4, 4)`` lands
    from the face at ``centre (3,)`` facing ``normal (3,)`` (unit): its face centre's
    distance and the angle between the face normals."""
    pose = np.asarray(world_from_part, dtype=float)
    facing = pose[:3, :3] @ [0.0, 0.0, -1.0]
    angle = np.degrees(np.arccos(np.clip(facing @ normal, -1.0, 1.0)))
    return float(np.linalg.norm(pose[:3, 3] - centre)), float(angle)


def site_scan(
    seed: int = 0,
    noise: float = 0.5,
    outliers: float = 0.15,
    centres: np.ndarray | None = None,
    normals: np.ndarray | None = None,
) -> Site:
    """A scan of a site with two nozzles, seen from one scanner.

    ``centres (2, 3)`` and ``normals (2, 3)``: the flanges' faces (default: 1.8 m apart,
    facing each other across x, one 400 mm higher and 300 mm aside, each tilted a few
    degrees at random with ``seed``). ``noise``: the deviation of each point (mm);
    ``outliers``: their share of the points.
    """
    rng = np.random.default_rng(seed)
    if centres is None:
        centres = np.array([[0.0, 0.0, 900.0], [1800.0, 300.0, 1300.0]])
        centres = centres + rng.uniform(-50.0, 50.0, size=(2, 3))
    if normals is None:
        normals = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]) + rng.normal(0.0, 0.05, (2, 3))
    normals = np.asarray(normals, dtype=float)
    normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    flange = trimesh.load(FLANGE, force="mesh")
    poses = [
        flange_pose(c, n, rng.uniform(0, np.pi))
        for c, n in zip(np.asarray(centres), normals, strict=True)
    ]
    surfaces = []
    for pose in poses:
        surfaces.append(flange.copy().apply_transform(pose))
        neck = trimesh.creation.cylinder(NECK_RADIUS, NECK_LENGTH, sections=96)
        neck.apply_translation([0.0, 0.0, WELD_END + NECK_LENGTH / 2.0])
        surfaces.append(neck.apply_transform(pose))
    low = np.minimum(*np.asarray(centres)) - [600.0, 900.0, 0.0]
    high = np.maximum(*np.asarray(centres)) + [600.0, 900.0, 0.0]
    floor = trimesh.creation.box(extents=[*(high - low)[:2], 10.0])
    floor.apply_translation([*(low + high)[:2] / 2.0, -5.0])
    surfaces.append(floor)
    for _ in range(4):
        box = trimesh.creation.box(extents=rng.uniform(150.0, 500.0, size=3))
        box.apply_translation([*rng.uniform(low[:2], high[:2]), box.extents[2] / 2.0])
        surfaces.append(box)
    scene = trimesh.util.concatenate(surfaces)
    scanner = np.array([(low[0] + high[0]) / 2.0, low[1] - 1500.0, 2200.0])
    points = _seen(scene, scanner, rng)
    points = points + rng.normal(scale=noise, size=points.shape)
    count = int(round(outliers / (1.0 - outliers) * len(points)))
    spread = rng.uniform(points.min(axis=0), points.max(axis=0), size=(count, 3))
    points = rng.permutation(np.concatenate([points, spread]))
    return Site(points, scanner, poses, np.asarray(centres, dtype=float), normals)


def _seen(scene: trimesh.Trimesh, scanner: np.ndarray, rng) -> np.ndarray:
    """The samples of ``scene`` that the ``scanner`` sees: per direction bin of
    ``ANGLE_STEP``, the nearest sample, and only where it faces the scanner."""
    count = int(DENSITY * scene.area)
    samples, faces = trimesh.sample.sample_surface(scene, count, seed=rng)
    rays = samples - scanner
    ranges = np.linalg.norm(rays, axis=1)
    facing = np.einsum("ij,ij->i", rays, scene.face_normals[faces]) < 0
    directions = rays / ranges[:, None]
    azimuth = np.arctan2(directions[:, 1], directions[:, 0])
    elevation = np.arcsin(np.clip(directions[:, 2], -1.0, 1.0))
    cells = np.stack([np.floor(azimuth / ANGLE_STEP), np.floor(elevation / ANGLE_STEP)], 1)
    _, cell = np.unique(cells.astype(np.int64), axis=0, return_inverse=True)
    order = np.lexsort((ranges, cell.ravel()))
    first = order[np.r_[True, np.diff(cell.ravel()[order]) != 0]]
    return samples[first[facing[first]]]
