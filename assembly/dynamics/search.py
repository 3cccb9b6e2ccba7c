"""The search for an obstacle flight's least-force path: every start, coarse to fine.

An obstacle problem is not convex: the path found depends on its start, and from a
path through an obstacle no local method can tell which way out is better. So a coarse
copy of the problem (``COARSEST`` samples) is solved from every start of
``detour_starts`` (by the interior point within ``QUICK_ITERATIONS``, else by SQP,
``particle.solve``), and the best feasible path kept. It is interpolated
to the full resolution (a cubic spline in time, whose forces are smooth where a
piecewise-linear path would kink at every coarse sample) and solved from there by the
interior point (``interior_point.solve_interior``), whose iterations do not grow with
the samples. Where the interior point does not converge within its iterations, SQP
goes on from where it stopped, its touching samples active from the start.
"""

import time
from dataclasses import replace

import numpy as np
from scipy.interpolate import CubicSpline

from assembly.core.status import past
from assembly.dynamics.interior_point import solve_interior
from assembly.dynamics.particle import (
    Layout,
    Particle,
    Trajectory,
    inequalities,
    measured,
    solve,
    straight_start,
)
from energies.tolerances import FEASIBLE_VIOLATION, PARALLEL_SINE

COARSEST = 51  # samples of the coarse copy of an obstacle problem
QUICK_ITERATIONS = 25  # of the interior point on a coarse start, before SQP takes it


def detour_starts(problem: Particle) -> list[np.ndarray]:
    """Starting paths for obstacle problems: the straight line, and detours around it.

    The detours add ``A sin(pi s)`` (s from 0 to 1 over the time span) to the straight
    line, with ``A`` twice the largest obstacle size, along the two directions across
    the line (in the horizontal plane first, then up, against gravity). The straight
    line itself is a start only where it clears the obstacles: through them, SQP
    cannot tell which way out is better (IPOPT fails there too).
    """
    line = straight_start(problem)
    chord = line[-1] - line[0]
    up = -np.asarray(problem.gravity, dtype=float)
    up = up / np.linalg.norm(up) if np.linalg.norm(up) > 0 else np.array([0.0, 0.0, 1.0])
    along = chord / np.linalg.norm(chord) if np.linalg.norm(chord) > 0 else np.cross(up, [1, 0, 0])
    side = np.cross(up, along)
    if np.linalg.norm(side) < PARALLEL_SINE:
        side = np.cross(along, [1.0, 0.0, 0.0] if abs(along[0]) < 0.9 else [0.0, 1.0, 0.0])
    side /= np.linalg.norm(side)
    over = np.cross(along, side)
    sizes = [r for _, r in problem.spheres] + [m.scale for m, _ in problem.meshes]
    amplitude = 2.0 * max(sizes, default=0.0)
    bump = np.sin(np.linspace(0.0, np.pi, problem.samples))[:, None]
    detours = [line + amplitude * bump * d for d in (side, -side, over)]
    values = inequalities(problem, Layout(problem.samples), line)[0]
    clear = values.size == 0 or values.min() >= 0
    return [line, *detours] if clear or amplitude == 0 else detours


def solve_best(
    problem: Particle,
    max_iterations: int = 50,
    max_seconds: float | None = None,
    deadline: float | None = None,
) -> Trajectory:
    """The best feasible trajectory from ``detour_starts``: coarse over every start, then
    fine by the interior point (see the module). ``iterations`` and ``seconds`` count both
    resolutions and every start; ``max_iterations`` bounds each solve.

    ``max_seconds`` (or a ``time.perf_counter`` ``deadline``) bounds the whole search:
    past it no further start or resolution is begun, the running solve stops, and the
    best trajectory so far is returned with ``time_limited`` set.
    """
    began = time.perf_counter()
    if deadline is None and max_seconds is not None:
        deadline = began + max_seconds
    obstacles = problem.planes or problem.spheres or problem.meshes
    if not obstacles or problem.samples <= COARSEST:
        best, iterations, limited = _every_start(problem, max_iterations, deadline)
    else:
        coarse = solve_best(replace(problem, samples=COARSEST), max_iterations, None, deadline)
        times = np.linspace(problem.start, problem.end, problem.samples)
        start = CubicSpline(coarse.t, coarse.x, axis=0)(times)
        if coarse.time_limited:
            best = replace(_as_it_is(problem, start, began), time_limited=True)
        else:
            best = _refined(problem, start, max_iterations, deadline)
        iterations = coarse.iterations + best.iterations
        limited = coarse.time_limited or best.time_limited
    return replace(
        best,
        iterations=iterations,
        seconds=time.perf_counter() - began,
        time_limited=limited,
        converged=best.converged and not limited,
    )


def _every_start(problem, max_iterations, deadline):
    """The best feasible trajectory over ``detour_starts`` (the last one where none is
    feasible), the iterations of all, and whether the deadline cut the search. Each
    start is solved by the interior point within ``QUICK_ITERATIONS`` (a start that
    clears the obstacles converges in about 20), else by SQP from the start again."""
    best, iterations, limited = None, 0, False
    starts = detour_starts(problem)
    for k, start in enumerate(starts):
        trajectory = _quick(problem, start, min(max_iterations, QUICK_ITERATIONS), deadline)
        if not trajectory.converged and not trajectory.time_limited:
            quick = trajectory.iterations
            trajectory = solve(
                problem, start=start, max_iterations=max_iterations, deadline=deadline
            )
            trajectory = replace(trajectory, iterations=quick + trajectory.iterations)
        iterations += trajectory.iterations
        limited = limited or trajectory.time_limited
        feasible = trajectory.constraint_violation <= FEASIBLE_VIOLATION
        if feasible and (best is None or trajectory.objective < best.objective):
            best = trajectory
        if k + 1 < len(starts) and past(deadline):  # starts left that are not tried
            limited = True
            break
    return (best if best is not None else trajectory), iterations, limited


def _quick(problem, start, max_iterations, deadline):
    """The interior point's trajectory from ``start (n, 3)``."""
    began = time.perf_counter()
    interior = solve_interior(problem, start, max_iterations=max_iterations, deadline=deadline)
    trajectory = measured(
        problem, interior.x, interior.phi, interior.iterations, began,
        interior.setup_seconds, interior.history, interior.converged,
    )  # fmt: skip
    return replace(trajectory, time_limited=interior.time_limited)


def _refined(problem, start, max_iterations, deadline):
    """The interior point's trajectory from ``start (n, 3)``, and SQP's after it where it
    stopped short of converging by its iterations."""
    trajectory = _quick(problem, start, max_iterations, deadline)
    if trajectory.converged or trajectory.time_limited:
        return trajectory
    onward = solve(
        problem, start=trajectory.x, max_iterations=max_iterations, touching=True,
        deadline=deadline,
    )  # fmt: skip
    return replace(
        onward,
        iterations=trajectory.iterations + onward.iterations,
        history=trajectory.history + onward.history[1:],
    )


def _as_it_is(problem, x, began):
    """The trajectory of positions ``x (n, 3)`` as they are, with the forces that the
    dynamics give them: what a search stopped at the time limit returns at the
    resolution it did not begin."""
    g = np.asarray(problem.gravity, dtype=float)
    h = problem.step
    phi = np.zeros_like(x)
    phi[1:-1] = x[2:] - 2 * x[1:-1] + x[:-2] - h * h * g
    return measured(problem, x, phi, 0, began, 0.0, [x], False)
