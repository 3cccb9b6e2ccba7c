import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from assembly.core.part import load_mesh
from assembly.fitting.overlap import CELLS, OverlapGrid
from tests.helpers import MESHES


@pytest.fixture(scope="module")
def tee():
    mesh = load_mesh(MESHES / "tee_equal.stl")
    return mesh, OverlapGrid(mesh.sample(20_000, seed=np.random.default_rng(0)))


def part_points(mesh, rotation, translation, keep):
    """Samples of the mesh whose height along x is in the lowest ``keep`` fraction, in a
    part frame from which ``x = R p + t`` carries them back."""
    points = mesh.sample(2000, seed=np.random.default_rng(1))
    points = points[points[:, 0] <= np.quantile(points[:, 0], keep)]
    return (points - translation) @ rotation


@pytest.mark.parametrize("keep", [1.0, 2 / 3])
def test_the_translation_of_a_whole_or_partial_copy_is_found_within_a_cell(tee, keep):
    mesh, grid = tee
    rotation = Rotation.from_rotvec([0.4, -1.1, 0.7]).as_matrix()
    translation = np.array([0.3, -0.2, 0.5]) * mesh.scale
    points = part_points(mesh, rotation, translation, keep)
    found, overlap = grid.translations(points, rotation[None])
    assert np.linalg.norm(found[0] - translation) < 0.5 * mesh.scale / CELLS
    assert overlap[0] > 0.9
    if keep < 1.0:  # the centroids do not match: that translation is more than a cell off
        centroid_shift = mesh.sample(4000).mean(axis=0) - rotation @ points.mean(axis=0)
        assert np.linalg.norm(centroid_shift - translation) > mesh.scale / CELLS


def test_each_rotation_of_a_batch_is_placed_as_if_alone(tee):
    mesh, grid = tee
    rotations = Rotation.from_rotvec([[0.0, 0.0, 0.0], [0.0, 2.0, 0.0], [1.0, 1.0, -1.0]])
    rotations = rotations.as_matrix()
    translation = np.array([0.0, -0.3, 0.2]) * mesh.scale
    points = part_points(mesh, rotations[1], translation, 1.0)
    found, overlap = grid.translations(points, rotations)
    assert np.linalg.norm(found[1] - translation) < 0.5 * mesh.scale / CELLS
    for k, rotation in enumerate(rotations):
        alone, alone_overlap = grid.translations(points, rotation[None])
        np.testing.assert_allclose(alone[0], found[k], atol=1e-9 * mesh.scale)
        assert alone_overlap[0] == pytest.approx(overlap[k])


def test_points_far_outside_the_window_are_left_out(tee):
    mesh, grid = tee
    points = mesh.sample(1000, seed=np.random.default_rng(3))
    clutter = np.random.default_rng(4).uniform(-20, 20, (30, 3)) * mesh.scale
    found, overlap = grid.translations(np.vstack([points, clutter]), np.eye(3)[None])
    clean_overlap = grid.translations(points, np.eye(3)[None])[1]
    assert np.linalg.norm(found[0]) < 0.5 * mesh.scale / CELLS
    assert overlap[0] == pytest.approx(clean_overlap[0] * 1000 / 1030, rel=1e-3)


def test_a_part_far_larger_than_the_target_overlaps_nowhere_and_no_points_are_refused(tee):
    mesh, grid = tee
    points = mesh.sample(500, seed=np.random.default_rng(6)) * 100.0
    found, overlap = grid.translations(points, np.eye(3)[None])
    assert overlap[0] == 0.0
    with pytest.raises(ValueError, match="no points"):
        grid.translations(np.zeros((0, 3)), np.eye(3)[None])
