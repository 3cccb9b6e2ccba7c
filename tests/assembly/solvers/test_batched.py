import numpy as np

from assembly.solvers.batched import solve_poses
from energies.rotations import exp


def sphere_problem(center):
    """Points of a unit sphere (its frame) onto a unit sphere at ``center``: residual
    ``|R p + t - center| - 1``, Jacobian ``[u, (R p) x u]`` with ``u`` the unit offset."""
    points = np.random.default_rng(0).normal(size=(200, 3))
    points /= np.linalg.norm(points, axis=1, keepdims=True)

    def evaluate(rotations, translations):
        offsets = points @ rotations.transpose(0, 2, 1)
        relative = offsets + translations[:, None] - center
        distance = np.linalg.norm(relative, axis=2)
        unit = relative / distance[..., None]
        return distance - 1.0, np.concatenate([unit, np.cross(offsets, unit)], axis=2)

    return evaluate


def test_every_pose_reaches_its_minimum_and_stops_by_the_step_rule():
    center = np.array([0.3, -0.2, 0.5])
    rng = np.random.default_rng(1)
    rotations = exp(rng.normal(size=(5, 3)))
    translations = center + rng.normal(size=(5, 3)) * 0.3
    result = solve_poses(
        sphere_problem(center), np.ones_like, rotations, translations, 40, 1.0, 1e-10
    )
    assert result.converged.all()
    np.testing.assert_allclose(result.translations, np.tile(center, (5, 1)), atol=1e-8)
    assert np.abs(result.values).max() < 1e-8
    np.testing.assert_array_equal(rotations, exp(np.random.default_rng(1).normal(size=(5, 3))))


def test_each_pose_only_ever_lowers_its_own_energy():
    center = np.zeros(3)
    evaluate = sphere_problem(center)
    rng = np.random.default_rng(2)
    rotations = exp(rng.normal(size=(4, 3)))
    translations = rng.normal(size=(4, 3))
    result = solve_poses(evaluate, np.ones_like, rotations, translations, 3, 1.0, 0.0)
    energies = [
        np.sum(evaluate(path[:, :3, :3], path[:, :3, 3])[0] ** 2, axis=1) for path in result.path
    ]
    assert np.all(np.diff(energies, axis=0) <= 0)
    assert not result.converged.any()  # a step tolerance of 0 is never met in 3 iterations
    assert len(result.path) == 4
