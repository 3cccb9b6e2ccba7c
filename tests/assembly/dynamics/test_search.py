import numpy as np
import pytest

from assembly.dynamics import search
from assembly.dynamics.particle import solve
from assembly.dynamics.search import detour_starts, solve_best
from tests.assembly.dynamics.flights import round_the_sphere


def test_a_coarse_start_the_interior_point_does_not_clear_goes_to_sqp(monkeypatch):
    problem = round_the_sphere(search.COARSEST)
    quick = solve_best(problem)
    monkeypatch.setattr(search, "QUICK_ITERATIONS", 1)
    slow = solve_best(problem)
    starts = detour_starts(problem)
    sqp = [solve(problem, start=start) for start in starts]
    assert quick.converged and slow.converged
    assert slow.iterations == len(starts) + sum(t.iterations for t in sqp)
    assert slow.objective == pytest.approx(min(t.objective for t in sqp), rel=1e-12)
    assert quick.objective == pytest.approx(slow.objective, rel=1e-9)


def test_the_full_resolution_starts_from_a_smooth_interpolation():
    problem = round_the_sphere(2001)
    result = solve_best(problem)
    assert result.converged and result.constraint_violation <= 1e-8
    coarse = solve_best(round_the_sphere(search.COARSEST))
    assert result.iterations - coarse.iterations <= 30  # the full-resolution solve
    assert np.abs(result.x[:, 1]).max() > 0.2  # round the sphere, not over it
