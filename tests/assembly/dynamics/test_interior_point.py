import time

import numpy as np
import pytest

from assembly.dynamics.interior_point import pinned, solve_interior
from assembly.dynamics.particle import Particle, measured, solve
from assembly.dynamics.search import detour_starts
from tests.assembly.dynamics.flights import G, many_spheres, rest_to_rest, round_the_sphere


def test_samples_fixed_by_positions_and_velocities_are_pinned():
    assert np.flatnonzero(pinned(rest_to_rest(11))).tolist() == [0, 1, 9, 10]
    between = Particle(samples=11, gravity=G, positions=[(0.05, (0, 0, 0))])
    assert not pinned(between).any()  # a position between two samples fixes neither
    alone = Particle(samples=11, gravity=G, velocities=[(0.5, (1, 0, 0))])
    assert not pinned(alone).any()


def flown(problem, start, **options):
    began = time.perf_counter()
    result = solve_interior(problem, start, **options)
    trajectory = measured(
        problem, result.x, result.phi, result.iterations, began, 0.0, [], result.converged
    )
    return result, trajectory


@pytest.mark.parametrize("side", [0, 1])
def test_the_interior_point_reaches_the_sqp_optimum_from_either_side(side):
    problem = round_the_sphere(101)
    start = detour_starts(problem)[side]
    result, trajectory = flown(problem, start)
    reference = solve(problem, start=start)
    assert result.converged and reference.converged
    assert trajectory.constraint_violation <= 1e-8
    assert trajectory.dynamics_violation < 1e-8 * 9.81
    assert trajectory.objective == pytest.approx(reference.objective, rel=1e-9)


def test_its_iterations_do_not_grow_with_the_samples():
    iterations = {}
    for n in (101, 1001, 8001):
        problem = round_the_sphere(n)
        result, trajectory = flown(problem, detour_starts(problem)[0])
        assert result.converged and trajectory.constraint_violation <= 1e-8
        iterations[n] = result.iterations
    assert max(iterations.values()) <= 30
    assert iterations[8001] <= iterations[101] + 5, iterations


def test_a_start_through_the_obstacles_is_pushed_out_of_them():
    problem = round_the_sphere(201)
    t = np.linspace(0.0, 1.0, problem.samples)
    through = np.column_stack([t, 0.1 * np.sin(np.pi * t), 0 * t])  # inside the sphere
    before = measured(problem, through, np.zeros_like(through), 0, 0.0, 0.0, [], False)
    assert before.constraint_violation > 0.1
    result, trajectory = flown(problem, through)
    assert result.converged and trajectory.constraint_violation <= 1e-8
    assert trajectory.objective == pytest.approx(123.52, abs=0.05)


def test_a_forest_of_spheres_is_cleared():
    rng = np.random.default_rng(5)
    centers = [0.5, 0.0, 0.1] + rng.normal(scale=0.02, size=(40, 3))
    problem = many_spheres(301, centers, rng.uniform(0.15, 0.25, size=40))
    result, trajectory = flown(problem, detour_starts(problem)[0])
    assert result.converged and trajectory.constraint_violation <= 1e-8


def test_it_stops_at_its_iteration_limit_and_deadline_unconverged():
    problem = round_the_sphere(401)
    start = detour_starts(problem)[0]
    result, _ = flown(problem, start, max_iterations=3)
    assert result.iterations == 3 and not result.converged and not result.time_limited
    assert len(result.history) == 4
    result, _ = flown(problem, start, deadline=time.perf_counter())
    assert result.time_limited and not result.converged and result.iterations == 0


def test_a_start_far_above_the_optimum_and_a_flight_needing_no_force_converge():
    problem = round_the_sphere(101)
    t = np.linspace(0.0, 1.0, problem.samples)
    start = np.column_stack([t, 0.45 * np.sin(np.pi * t), 0 * t])
    start[1:-1] += np.random.default_rng(0).normal(scale=0.01, size=(problem.samples - 2, 3))
    result, trajectory = flown(problem, start, max_iterations=100)
    assert result.converged and trajectory.constraint_violation <= 1e-8
    # round the sphere (123.47) or, from this rough start, over it (139.43): both optima
    assert min(abs(trajectory.objective - 123.47), abs(trajectory.objective - 139.43)) < 0.05
    still = Particle(
        samples=51, gravity=(0.0, 0.0, 0.0),
        positions=[(0.0, (0, 0, 0)), (1.0, (0, 0, 0))], velocities=[(0.0, (0, 0, 0))],
        planes=[(np.zeros(3), np.array([0.0, 0.0, 1.0]))],
    )  # fmt: skip
    result, trajectory = flown(still, np.zeros((51, 3)), max_iterations=100)
    assert result.converged and trajectory.objective < 1e-12
