"""The starting poses of a fit's search, which do not depend on the part's given pose.

The principal axes of both surfaces give the four proper sign flips of the axes; with
a uniform sample of rotations they make the candidate rotations, each placed by the
translation that lays ``OVERLAP_SAMPLES`` samples best onto the target's surface (an
FFT correlation on a coarse grid, ``assembly.fitting.overlap``: a partial scan's
centroid is not the target's).
"""

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from assembly.fitting.overlap import OverlapGrid

RANDOM_ROTATIONS = 120
OVERLAP_SAMPLES = 300  # points that place each candidate rotation (``assembly.fitting.overlap``)
TARGET_SAMPLES = 20_000  # of the target surface, for the overlap grid
FRAME_SAMPLES = 4000  # of each surface, for its principal axes


def surface_samples(surface: trimesh.Trimesh | np.ndarray, count: int, seed: int) -> np.ndarray:
    """``(count, 3)`` area-weighted samples of a mesh, or (at most ``count`` of) the
    points ``(n, 3)`` given, in the surface's frame."""
    if isinstance(surface, np.ndarray):
        return (
            surface
            if len(surface) <= count
            else surface[np.random.default_rng(seed).choice(len(surface), count, replace=False)]
        )
    return surface.sample(int(count), seed=np.random.default_rng(seed))


def surface_frame(
    surface: trimesh.Trimesh | np.ndarray, count: int, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """Centroid ``(3,)`` and principal axes ``(3, 3)`` (columns, largest spread first,
    a right-handed frame) of ``count`` samples of a mesh or point set, in its frame."""
    points = surface_samples(surface, count, seed)
    centroid = points.mean(axis=0)
    _, vectors = np.linalg.eigh(np.cov((points - centroid).T))
    vectors = vectors[:, ::-1]
    if np.linalg.det(vectors) < 0:
        vectors[:, 2] *= -1
    return centroid, vectors


def candidate_poses(
    part: trimesh.Trimesh | np.ndarray,
    target: trimesh.Trimesh | np.ndarray,
    points: np.ndarray,
    seed: int,
) -> np.ndarray:
    """Starting poses: principal-axis flips and uniformly sampled rotations.

    Each rotation is placed by the translation that lays ``points`` best onto the
    target's surface (``assembly.fitting.overlap``); where none of them comes near the
    surface (a part far larger than the target), by the centroids.

    Parameters
    ----------
    part : the part's mesh or ``(n, 3)`` points, part frame
    target : the target's mesh or ``(n, 3)`` points, target frame
    points : (m, 3) float, the part's samples in the order the fit uses them, part
        frame; the first ``OVERLAP_SAMPLES`` place the rotations
    seed : of the samples and the random rotations

    Returns
    -------
    (4 + RANDOM_ROTATIONS, 4, 4) float, target from part
    """
    part_centre, part_axes = surface_frame(part, FRAME_SAMPLES, seed)
    target_centre, target_axes = surface_frame(target, FRAME_SAMPLES, seed + 1)
    flips = [np.diag(d) for d in ([1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1])]
    rotations = [target_axes @ f @ part_axes.T for f in flips]
    rotations += list(Rotation.random(RANDOM_ROTATIONS, random_state=seed).as_matrix())
    rotations = np.array(rotations)
    grid = OverlapGrid(surface_samples(target, TARGET_SAMPLES, seed + 2))
    poses = np.tile(np.eye(4), (len(rotations), 1, 1))
    poses[:, :3, :3] = rotations
    translations, overlap = grid.translations(points[:OVERLAP_SAMPLES], rotations)
    centred = target_centre - rotations @ part_centre
    poses[:, :3, 3] = np.where(overlap[:, None] > 0, translations, centred)
    return poses
