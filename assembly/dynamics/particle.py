"""Spacetime constraints for a particle (Witkin & Kass 1988), solved by sparse SQP.

Samples ``x_0..x_{n-1}`` at ``t_i = start + i h``, forces ``f_i`` at the interior
samples ``i = 1..n-2``; dynamics ``m (x_{i+1} - 2 x_i + x_{i-1}) / h^2 - f_i - m g = 0``
there; objective ``R = h sum |f_i|^2``. Constraints: positions and velocities at a
time (a velocity at sample ``k`` is ``(x_k - x_{k-1}) / h``, ``(x_1 - x_0) / h`` at the
first; a time between two samples constrains the linear interpolation of the two
samples' positions or velocities), and inequalities at every sample: above a plane,
outside a sphere, outside a mesh (its implicit function, with a margin).

The unknowns are the positions and the scaled forces ``phi_i = (h^2 / m) f_i`` (a
position change), so that the dynamics rows read
``x_{i+1} - 2 x_i + x_{i-1} - phi_i = h^2 g`` with coefficients of order one whatever
``h``; ``R`` is ``(m^2 / h^3) sum |phi_i|^2``, a constant times ``sum |phi_i|^2``, whose
Hessian ``2 I`` the solver uses (the minimizer does not depend on the constant; ``m/h^2``
would reach 1e10 at n = 100,000). Each SQP iteration (``solve``) solves the quadratic
program with the constraints linearized by one sparse KKT solve per active-set change
(``assembly.solvers.sqp.solve_kkt``); with equalities only it is exact at once. With
obstacles, ``assembly.dynamics.search`` runs it over the starts of a coarse copy of the
problem and ``assembly.dynamics.interior_point`` solves the full one.
Unknowns are ordered by time (``x_0, x_1, phi_1, x_2, phi_2, ...``), so the KKT matrix
is banded: the forces are condensed out (their Hessian is diagonal), each multiplier
sits among its row's samples, and LAPACK's band LU with partial pivoting factors the
rest in time linear in ``n`` (``assembly.solvers.banded``). With equalities only the
three axes share one matrix, which ``AxisSystem`` writes straight into band storage.

The state is written per sample (``x`` then ``f``), so that a rigid part's pose and
wrench can take the particle's place later.
"""

import time
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from assembly.core.state import Constraints
from assembly.core.status import past
from assembly.dynamics.axis_system import DIM, AxisSystem
from assembly.solvers.banded import BandedLU, NotBanded, refined_solve
from assembly.solvers.sqp import solve_kkt, solve_qp
from energies.implicit import MeshImplicit
from energies.tolerances import (
    MULTIPLIER_SIGN,
    ON_SAMPLE,
    SPACETIME_STEP_TOLERANCE,
    TOUCHING,
)


@dataclass
class Trajectory:
    """A solved trajectory: ``t (n,)``, ``x (n, 3)``, ``f (n, 3)`` (zero at both ends)."""

    t: np.ndarray
    x: np.ndarray
    f: np.ndarray
    objective: float
    dynamics_violation: float  # largest |m a - f - m g|, in force units
    constraint_violation: (
        float  # largest violation of the position, velocity and inequality constraints
    )
    iterations: int
    seconds: float
    setup_seconds: float
    history: list[np.ndarray] = field(default_factory=list)  # x (n, 3) of every iterate
    converged: bool = True  # the SQP stopped by its step rule, not by the iteration limit
    time_limited: bool = False  # it stopped at the time limit


@dataclass
class Particle:
    """The problem: mass, gravity, time span and constraints.

    ``positions`` and ``velocities`` hold ``(time, value (3,))`` pairs, ``planes``
    ``(point (3,), unit normal (3,))``, ``spheres`` ``(center (3,), radius)`` and
    ``meshes`` ``(MeshImplicit, margin)``, all in the world frame.
    """

    mass: float = 1.0
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    start: float = 0.0
    end: float = 1.0
    samples: int = 101
    positions: list[tuple[float, npt.ArrayLike]] = field(default_factory=list)
    velocities: list[tuple[float, npt.ArrayLike]] = field(default_factory=list)
    planes: list[tuple[npt.ArrayLike, npt.ArrayLike]] = field(default_factory=list)
    spheres: list[tuple[npt.ArrayLike, float]] = field(default_factory=list)
    meshes: list[tuple[MeshImplicit, float]] = field(default_factory=list)

    @property
    def step(self) -> float:
        """The time step ``h`` between samples."""
        return (self.end - self.start) / (self.samples - 1)

    def index(self, t: float) -> int:
        """The sample nearest to time ``t``."""
        return int(np.clip(round((t - self.start) / self.step), 0, self.samples - 1))

    def weights(self, t: float) -> list[tuple[int, float]]:
        """``[(sample, weight)]`` that interpolate linearly to time ``t``: one sample where
        ``t`` lies on it (within ``ON_SAMPLE`` of a step), else the two around it."""
        position = (t - self.start) / self.step
        k = int(np.clip(np.floor(position), 0, self.samples - 1))
        s = position - k
        if s <= ON_SAMPLE or k == self.samples - 1:
            return [(k, 1.0)]
        if s >= 1.0 - ON_SAMPLE:
            return [(k + 1, 1.0)]
        return [(k, 1.0 - s), (k + 1, s)]

    def on_samples(self) -> bool:
        """Whether every position and velocity constraint lies on a sample."""
        times = [t for t, _ in self.positions + self.velocities]
        return all(len(self.weights(t)) == 1 for t in times)


class Layout:
    """Column of each unknown in the time-ordered vector ``x_0, x_1, f_1, ..., x_{n-1}``.

    ``dim`` numbers per sample: 3 for the particle, 1 for one axis of it.
    """

    def __init__(self, n: int, dim: int = DIM) -> None:
        self.n, self.dim = n, dim
        interior = np.arange(1, n - 1)
        self.x_start = np.concatenate([[0], dim + 2 * dim * (np.arange(1, n) - 1)])
        self.f_start = dim + 2 * dim * (interior - 1) + dim
        self.size = dim * n + dim * (n - 2)

    def x_columns(self, samples: npt.ArrayLike) -> np.ndarray:
        """Columns ``(k, dim)`` of the positions of samples ``(k,)``."""
        return self.x_start[np.asarray(samples)][:, None] + np.arange(self.dim)

    def f_columns(self, samples: npt.ArrayLike) -> np.ndarray:
        """Columns ``(k, dim)`` of the scaled forces of interior samples ``(k,)``."""
        return self.f_start[np.asarray(samples) - 1][:, None] + np.arange(self.dim)

    def split(self, vector: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions ``x (n, dim)`` and scaled forces ``f (n, dim)`` (zero at both ends) of
        a vector ``(size,)``."""
        x = vector[self.x_columns(np.arange(self.n))]
        f = np.zeros((self.n, self.dim))
        f[1:-1] = vector[self.f_columns(np.arange(1, self.n - 1))]
        return x, f

    def join(self, x: np.ndarray, f: np.ndarray) -> np.ndarray:
        """The vector ``(size,)`` of positions ``x (n, dim)`` and scaled forces ``f (n, dim)``."""
        out = np.zeros(self.size)
        out[self.x_columns(np.arange(self.n))] = x
        out[self.f_columns(np.arange(1, self.n - 1))] = f[1:-1]
        return out


def _rows(count, width):
    return np.repeat(np.arange(count), width)


def linear_constraints(problem: Particle, layout: Layout) -> tuple[sp.csr_matrix, np.ndarray]:
    """Equalities ``A S = b``: scaled dynamics, positions, velocities (all linear).

    With ``layout.dim`` 3 the right-hand side is ``(rows,)``; with 1 (one axis, the
    same matrix for each) it is ``(rows, 3)``, a column per axis.
    """
    n, h, d = problem.samples, problem.step, layout.dim
    g = np.asarray(problem.gravity, dtype=float)
    blocks, rhs = [], []
    interior = np.arange(1, n - 1)
    k = len(interior)

    def values(vectors):
        vectors = np.atleast_2d(vectors)
        return vectors.reshape(-1) if d == DIM else vectors

    if k:
        # x_{i+1} - 2 x_i + x_{i-1} - phi_i = h^2 g, one row per interior sample and axis
        # in time order x_{i-1} < x_i < phi_i < x_{i+1}: each row's columns come sorted
        columns = np.stack(
            [
                layout.x_columns(interior - 1),
                layout.x_columns(interior),
                layout.f_columns(interior),
                layout.x_columns(interior + 1),
            ],
            axis=-1,
        )
        data = np.broadcast_to([1.0, -2.0, -1.0, 1.0], columns.shape)
        blocks.append(
            sp.csr_matrix(
                (data.ravel(), columns.ravel(), 4 * np.arange(d * k + 1)),
                shape=(d * k, layout.size),
            )
        )
        rhs.append(values(np.tile(h * h * g, (k, 1))))

    def row(coefficients):
        samples = list(coefficients)
        cols = layout.x_columns(samples).ravel()
        data = np.repeat([coefficients[i] for i in samples], d)
        rows = np.tile(np.arange(d), len(samples))
        return sp.csr_matrix((data, (rows, cols)), shape=(d, layout.size))

    for t, value in problem.positions:
        blocks.append(row(dict(problem.weights(t))))
        rhs.append(values(np.asarray(value, dtype=float)))
    for t, value in problem.velocities:
        coefficients = {}
        for i, weight in problem.weights(t):  # h v_i = x_i - x_{i-1}, and v_0 = v_1
            i = max(i, 1)
            coefficients[i] = coefficients.get(i, 0.0) + weight
            coefficients[i - 1] = coefficients.get(i - 1, 0.0) - weight
        blocks.append(row(coefficients))
        rhs.append(values(h * np.asarray(value, dtype=float)))
    if not blocks:
        return sp.csr_matrix((0, layout.size)), np.zeros((0,) if d == DIM else (0, DIM))
    return sp.vstack(blocks, format="csr"), np.concatenate(rhs)


def inequalities(
    problem: Particle, layout: Layout, x: np.ndarray
) -> tuple[np.ndarray, sp.csr_matrix, tuple[np.ndarray, np.ndarray]]:
    """The inequalities ``c >= 0`` at ``x``: values ``c (q,)``, Jacobian ``(q, size)``, and
    the blocks of ``solve_qp``: each row's sample ``(q,)`` and its gradient ``(q, 3)``
    in that sample's position."""
    values, samples, gradients = inequality_rows(problem, x)
    jacobian = sp.csr_matrix(
        (gradients.ravel(), layout.x_columns(samples).ravel(), DIM * np.arange(samples.size + 1)),
        shape=(samples.size, layout.size),
    )
    return values, jacobian, (samples, gradients)


def inequality_rows(problem: Particle, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The inequalities ``c >= 0`` at ``x (n, 3)``, a row per obstacle and sample (planes,
    then spheres, then meshes): values ``(q,)``, samples ``(q,)`` and gradients in the
    sample's position ``(q, 3)``."""
    n = problem.samples
    values, gradients = [], []
    for point, normal in problem.planes:
        values.append((x - point) @ normal)
        gradients.append(np.tile(normal, (n, 1)))
    for center, radius in problem.spheres:
        offset = x - center
        distance = np.linalg.norm(offset, axis=1)
        safe = np.where(distance > 0, distance, 1.0)
        values.append(distance - radius)
        gradients.append(offset / safe[:, None])
    for implicit, margin in problem.meshes:
        value, gradient = implicit.implicit(x)
        values.append(value - margin)
        gradients.append(gradient)
    samples = np.tile(np.arange(n), len(values))
    if not values:
        return np.zeros(0), samples, np.zeros((0, DIM))
    return np.concatenate(values), samples, np.concatenate(gradients)


def inequality_curvature(
    problem: Particle, x: np.ndarray, rows: np.ndarray, weights: np.ndarray
) -> np.ndarray:
    """``(n, 3, 3)``: per sample, the sum of ``weights (k,)`` times the Hessians in
    position of the inequality rows ``rows (k,)`` (numbered as ``inequality_rows`` gives
    them). A plane's Hessian is zero and a sphere's ``(I - u u^T) / d`` at distance
    ``d`` from its centre along ``u``; a mesh's is left out (its distance's curvature is
    not at hand), so that the sum is a part of the whole where meshes are near."""
    n = problem.samples
    first = n * len(problem.planes)
    chosen = (rows >= first) & (rows < first + n * len(problem.spheres))
    sphere, samples = np.divmod(rows[chosen] - first, n)
    centers = np.array([center for center, _ in problem.spheres]).reshape(-1, DIM)
    offset = x[samples] - centers[sphere]
    distance = np.maximum(np.linalg.norm(offset, axis=1), np.finfo(float).tiny)
    unit = offset / distance[:, None]
    hessian = (np.eye(DIM) - unit[:, :, None] * unit[:, None, :]) / distance[:, None, None]
    weighted = (weights[chosen, None, None] * hessian).reshape(-1, DIM * DIM)
    sums = [np.bincount(samples, weighted[:, k], minlength=n) for k in range(DIM * DIM)]
    return np.stack(sums, axis=-1).reshape(n, DIM, DIM)


def straight_start(problem: Particle) -> np.ndarray:
    """``x (n, 3)``: the straight line through the position constraints in time order."""
    times = np.linspace(problem.start, problem.end, problem.samples)
    if not problem.positions:
        return np.zeros((problem.samples, DIM))
    known = sorted(
        ((problem.index(t), np.asarray(v, dtype=float)) for t, v in problem.positions),
        key=lambda entry: entry[0],
    )
    at = np.array([times[i] for i, _ in known])
    values = np.array([v for _, v in known])
    return np.stack([np.interp(times, at, values[:, d]) for d in range(DIM)], axis=1)


def _solve_by_axis(problem):
    """The equality-only problem, whose three axes share one KKT matrix.

    Returns ``x (n, 3)``, ``phi (n, 3)``, the largest constraint violation and the
    seconds spent building the system.

    The one-axis KKT system, with the forces condensed out (``phi_i = y_i / 2`` for the
    multiplier ``y_i`` of the dynamics row ``i``), is

        [[0, D^T, C^T], [D, -I/2, 0], [C, 0, 0]] (x, y, z) = (0, h^2 g, b)

    with ``D`` the second differences and ``C`` the position and velocity rows. It is
    written straight into band storage in time order (``AxisSystem``) and factored
    once for the three right-hand sides. Where it is singular (too few constraints, or
    repeated ones) the general sparse path gives the minimum-norm solution instead.
    """
    began = time.perf_counter()
    system = AxisSystem(problem)
    setup = time.perf_counter() - began
    if not (problem.on_samples() and system.determined()):
        return _solve_by_axis_sparse(problem, setup)
    try:
        factor = BandedLU.from_entries(system.size, system.order(), system.entries())
        solution = refined_solve(factor, system.product, system.rhs, largest=2.0)
    except (np.linalg.LinAlgError, NotBanded):
        return _solve_by_axis_sparse(problem, setup)
    n = problem.samples
    x = solution[:n]
    phi = np.zeros_like(x)
    phi[1:-1] = solution[n : 2 * n - 2] / 2.0
    violation = np.abs(system.constraint_rows(x) - system.rhs[2 * n - 2 :])
    return x, phi, float(violation.max(initial=0.0)), setup


def _solve_by_axis_sparse(problem, setup):
    """``_solve_by_axis`` by the general KKT solve, which regularizes where singular."""
    layout = Layout(problem.samples, dim=1)
    a_eq, b_eq = linear_constraints(problem, layout)
    hessian = sp.diags(np.where(_is_force(layout), 2.0, 0.0), format="csr")
    kkt = solve_kkt(
        hessian, np.zeros((layout.size, DIM)), a_eq, -b_eq, regularization=0, banded=True
    )
    x = kkt.step[layout.x_columns(np.arange(layout.n))[:, 0]]
    phi = np.zeros_like(x)
    phi[1:-1] = kkt.step[layout.f_columns(np.arange(1, layout.n - 1))[:, 0]]
    residual = a_eq @ kkt.step - b_eq
    violation = np.abs(residual[layout.n - 2 :]).max(initial=0.0)  # after the dynamics rows
    return x, phi, float(violation), setup


def solve(
    problem: Particle,
    start: npt.ArrayLike | None = None,
    max_iterations: int = 50,
    tolerance: float = SPACETIME_STEP_TOLERANCE,
    touching: bool = False,
    deadline: float | None = None,
) -> Trajectory:
    """Minimize the force used; returns a ``Trajectory``.

    ``start`` is the starting path ``x (n, 3)`` (default: the straight line through the
    position constraints). The obstacle problems are not convex: the path found
    depends on the start. ``touching``: the inequalities that the start meets within
    ``1e-6`` of its obstacles' sizes are active from the first iteration (a start
    interpolated from a solved path touches where the solution does). Past ``deadline``
    (``time.perf_counter``) the SQP stops after its current iteration, with
    ``time_limited`` set.
    """
    began = time.perf_counter()
    n = problem.samples
    if n < 3:
        raise ValueError("a trajectory needs at least 3 samples")
    if not (problem.planes or problem.spheres or problem.meshes):
        x, phi, violation, setup = _solve_by_axis(problem)
        return _trajectory(problem, x, phi, violation, 1, began, setup, [x], True)
    layout = Layout(n)
    a_eq, b_eq = linear_constraints(problem, layout)
    hessian = sp.diags(np.where(_is_force(layout), 2.0, 0.0), format="csr")
    x = straight_start(problem) if start is None else np.asarray(start, dtype=float)
    vector = layout.join(x, np.zeros((n, DIM)))
    setup = time.perf_counter() - began
    history = [x.copy()]
    iterations, converged, limited = 0, False, False
    active = np.zeros(0, dtype=np.int64)
    if touching:
        c_in = inequalities(problem, layout, x)[0]
        active = np.flatnonzero(c_in <= TOUCHING * size_of(problem))
    while iterations < max_iterations:
        iterations += 1
        c_in, a_in, blocks = inequalities(problem, layout, x)
        gradient = hessian @ vector
        c_eq = a_eq @ vector - b_eq
        constraints = Constraints(c_eq, a_eq, c_in, a_in)
        step, _, mu_in, active = solve_qp(
            hessian,
            gradient,
            constraints,
            regularization=0,
            banded=True,
            active=active,
            blocks=blocks,
        )
        vector = vector + step
        x = layout.split(vector)[0]
        history.append(x.copy())
        # stationary where the step is nil and no active inequality pulls the wrong way
        settled = mu_in.min(initial=0.0) >= -MULTIPLIER_SIGN * max(
            1.0, np.abs(mu_in).max(initial=0.0)
        )
        if np.abs(step).max(initial=0.0) <= tolerance * max(1.0, np.abs(vector).max()):
            converged = settled
            break
        if _linear(problem):  # the QP was the problem: its solution is exact where it settled
            converged = settled
            break
        if past(deadline):
            limited = True
            break
    x, phi = layout.split(vector)
    trajectory = measured(problem, x, phi, iterations, began, setup, history, converged)
    return replace(trajectory, time_limited=limited)


def measured(
    problem: Particle,
    x: np.ndarray,
    phi: np.ndarray,
    iterations: int,
    began: float,
    setup: float,
    history: list[np.ndarray],
    converged: bool,
) -> Trajectory:
    """The ``Trajectory`` of positions ``x (n, 3)`` and scaled forces ``phi (n, 3)``,
    with its largest violation of the position, velocity and inequality constraints;
    ``began`` is the ``time.perf_counter`` the solve began at."""
    layout = Layout(problem.samples)
    a_eq, b_eq = linear_constraints(problem, layout)
    c_eq = a_eq @ layout.join(x, phi) - b_eq
    c_in = inequalities(problem, layout, x)[0]
    rows = DIM * (problem.samples - 2)
    violation = max(np.abs(c_eq[rows:]).max(initial=0.0), (-c_in).max(initial=0.0), 0.0)
    return _trajectory(problem, x, phi, violation, iterations, began, setup, history, converged)


def _trajectory(problem, x, phi, violation, iterations, began, setup, history, converged):
    """The ``Trajectory`` of positions and scaled forces: forces, objective, dynamics check."""
    h, m = problem.step, problem.mass
    g = np.asarray(problem.gravity, dtype=float)
    f = m * phi / (h * h)
    acceleration = (x[2:] - 2 * x[1:-1] + x[:-2]) / (h * h)
    dynamics = np.abs(m * acceleration - f[1:-1] - m * g).max(initial=0.0)
    return Trajectory(
        t=np.linspace(problem.start, problem.end, problem.samples),
        x=x,
        f=f,
        objective=float(h * np.sum(f**2)),
        dynamics_violation=float(dynamics),
        constraint_violation=float(violation),
        iterations=iterations,
        seconds=time.perf_counter() - began,
        setup_seconds=setup,
        history=history,
        converged=converged,
    )


def size_of(problem: Particle) -> float:
    """A length of the problem: the largest obstacle, or 1."""
    sizes = [r for _, r in problem.spheres] + [m.scale for m, _ in problem.meshes]
    return max(sizes, default=1.0)


def _linear(problem):
    return not problem.spheres and not problem.meshes


def _is_force(layout):
    mask = np.zeros(layout.size, dtype=bool)
    mask[layout.f_columns(np.arange(1, layout.n - 1)).ravel()] = True
    return mask
