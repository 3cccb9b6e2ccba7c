"""One part's path: exact Jacobians, the closed forms of a free body, clearance kept."""

import numpy as np
import pytest
import trimesh

from assembly.dynamics.motion.body import body_of
from assembly.dynamics.motion.path import PathProblem, eased, solve_path
from assembly.dynamics.particle import Particle
from assembly.dynamics.particle import solve as solve_particle
from energies.implicit import MeshImplicit
from energies.rotations import exp


def pose(rotation_vector, translation):
    out = np.eye(4)
    out[:3, :3] = exp(np.asarray(rotation_vector, dtype=float))
    out[:3, 3] = translation
    return out


def box_body():
    mesh = trimesh.creation.box(extents=(40.0, 20.0, 10.0))
    mesh.apply_translation([15.0, -5.0, 2.0])  # the centre of mass off the part origin
    return body_of(mesh, samples=24)


def test_dynamics_and_clearance_jacobians_match_central_differences():
    rng = np.random.default_rng(0)
    body = box_body()
    obstacle = MeshImplicit(trimesh.creation.icosphere(subdivisions=2, radius=30.0))
    problem = PathProblem(
        body, pose([0.3, -0.2, 0.5], [80.0, 0, 0]), pose([1.2, 0.4, -0.3], [0, 90.0, 10.0]),
        2.0, 9, obstacles=obstacle, margin=1.0,
    )  # fmt: skip
    path = problem.moved(problem.straight(), 0.05 * rng.normal(size=problem.size))
    for function in (problem.residual, problem.clearance):
        values, matrix = function(path, jacobian=True)
        numeric = np.zeros(matrix.shape)
        for j in range(problem.size):
            step = np.zeros(problem.size)
            step[j] = 1e-6
            plus = function(problem.moved(path, step))[0]
            minus = function(problem.moved(path, -step))[0]
            numeric[:, j] = (plus - minus) / 2e-6
        dense = matrix.toarray()
        assert np.abs(dense).max() > 0
        np.testing.assert_allclose(dense, numeric, rtol=1e-5, atol=1e-5 * np.abs(dense).max())


def test_a_rest_to_rest_translation_has_the_particles_optimum():
    body = box_body()
    start = pose([0.4, 0.1, -0.2], [0.0, 0.0, 0.0])
    end = start.copy()
    end[:3, 3] = [300.0, -120.0, 80.0]
    n = 41
    solved = solve_path(PathProblem(body, start, end, 2.0, n), tolerance=1e-10)
    centres = solved.path.translations + solved.path.rotations @ body.com
    particle = Particle(mass=body.mass, gravity=(0.0, 0.0, 0.0), end=2.0, samples=n)
    first = start[:3, :3] @ body.com + start[:3, 3]
    last = end[:3, :3] @ body.com + end[:3, 3]
    h = 2.0 / (n - 1)
    particle.positions = [(0.0, first), (2.0, last)]
    particle.velocities = [(h, np.zeros(3)), (2.0, np.zeros(3))]  # rest: x_0 = x_1, x_n-2 = x_n-1
    expected = solve_particle(particle).x
    assert solved.converged
    np.testing.assert_allclose(centres, expected, atol=1e-9 * 300.0)
    still = np.broadcast_to(start[:3, :3], (n, 3, 3))
    np.testing.assert_allclose(solved.path.rotations, still, atol=1e-9)
    force = np.abs(solved.path.forces).max()
    assert np.abs(solved.path.torques).max() / body.length <= 1e-9 * force


def test_a_turn_about_a_principal_axis_has_the_same_cubic():
    body = box_body()
    axes = np.linalg.eigh(body.inertia)[1]
    axis = axes[:, 0]
    angle = 2.0
    start = np.eye(4)
    start[:3, 3] = -body.com  # the centre of mass at the origin
    end = pose(angle * axis, np.zeros(3))
    end[:3, 3] = -(end[:3, :3] @ body.com)  # turned about the centre of mass
    n = 41
    solved = solve_path(PathProblem(body, start, end, 2.0, n), tolerance=1e-10)
    assert solved.converged
    turned = np.array([np.linalg.norm(v) for v in
                       [Rotation_vector(r) for r in solved.path.rotations]])  # fmt: skip
    particle = Particle(mass=1.0, gravity=(0.0, 0.0, 0.0), end=2.0, samples=n)
    h = 2.0 / (n - 1)
    particle.positions = [(0.0, np.zeros(3)), (2.0, [angle, 0.0, 0.0])]
    particle.velocities = [(h, np.zeros(3)), (2.0, np.zeros(3))]
    expected = solve_particle(particle).x[:, 0]
    np.testing.assert_allclose(turned, expected, atol=1e-9)
    centres = solved.path.translations + solved.path.rotations @ body.com
    np.testing.assert_allclose(centres, 0.0, atol=1e-9)


def Rotation_vector(rotation):  # noqa: N802
    from energies.rotations import log

    return log(rotation)


def test_a_path_keeps_clear_of_an_obstacle_in_the_way():
    body = box_body()
    ball = trimesh.creation.icosphere(subdivisions=3, radius=25.0)
    ball.apply_translation([0.0, 28.0, 0.0])
    obstacle = MeshImplicit(ball)
    start, end = pose([0, 0, 0], [-150.0, 0.0, 0.0]), pose([0, 0, 0], [150.0, 0.0, 0.0])
    problem = PathProblem(body, start, end, 2.0, 31, obstacles=obstacle, margin=2.0)
    assert problem.clearance(problem.straight())[0].min() < -3.0  # the straight path grazes it
    solved = solve_path(problem)
    assert solved.converged and solved.clearance >= 2.0 - 1e-6 * body.length


def test_a_path_keeps_above_the_floor():
    body = box_body()
    start, end = pose([0, 0, 0], [-150.0, 0.0, 40.0]), pose([0, 0, 0], [150.0, 0.0, 40.0])
    floor = 35.0  # the box's lowest points start and end 37 mm up; the straight path is clear
    problem = PathProblem(body, start, end, 2.0, 21, floor=floor)
    assert problem.clearance(problem.straight())[0].min() == pytest.approx(2.0, abs=0.5)
    rotations, translations = eased(start, end, 21)
    translations[:, 2] -= 20.0 * np.sin(np.linspace(0.0, np.pi, 21))  # dips under the floor
    first = problem.path(rotations, translations)
    assert problem.clearance(first)[0].min() < 0
    solved = solve_path(problem, first)
    assert solved.converged and solved.clearance >= -1e-6 * body.length


def test_a_path_past_its_deadline_stops_with_its_first_path():
    import time

    body = box_body()
    ball = trimesh.creation.icosphere(subdivisions=3, radius=25.0)
    ball.apply_translation([0.0, 28.0, 0.0])
    start, end = pose([0, 0, 0], [-150.0, 0.0, 0.0]), pose([0, 0, 0], [150.0, 0.0, 0.0])
    problem = PathProblem(body, start, end, 2.0, 31, obstacles=MeshImplicit(ball), margin=2.0)
    solved = solve_path(problem, deadline=time.perf_counter())
    assert solved.iterations == 0 and not solved.converged
    np.testing.assert_array_equal(solved.path.translations, problem.straight().translations)
