"""One part's path as a spacetime problem: pose samples, Newton-Euler dynamics, clearance.

Samples ``(R_i, t_i)``, ``i = 0..n-1`` at ``t_i = i h``; the part rests at both ends:
samples 0 and 1 are the start pose, ``n-2`` and ``n-1`` the end pose, and the samples
between are unknowns, moved by the increments of ``energies.rotations``. Force ``f_i``
and torque ``tau_i`` (about the centre of mass, world axes) act at the interior samples
``i = 1..n-2``. Dynamics, discretized as the particle's, 6 rows a sample:

    m (c_{i+1} - 2 c_i + c_{i-1}) / h^2 - f_i = 0      c_i = R_i p + t_i, the centre of mass
    (L_{i+1/2} - L_{i-1/2}) / h - tau_i = 0           L_{j+1/2} = R_j I R_j^T phi_j / h

with ``phi_j = Log(R_{j+1} R_j^T)``: the angular momentum over each step, so that a
torque-free path keeps it exactly. The dynamics are linear in the forces and torques,
which are therefore eliminated: each is what its row gives from the poses, so that the
dynamics hold exactly and the unknowns are the poses alone (the same optimum as with
forces as unknowns and the dynamics as equalities). There is no gravity: the effort is
what it takes to move the part, as if it were held weightless.

Objective ``h sum(|f_i|^2 + |tau_i|^2 / L^2)`` with ``L`` the part's length scale
(``Body.length``). Clearance: every surface sample of the part at every unknown sample
keeps ``margin`` from the parts in place, through the signed distance of their union
(``energies.implicit.MeshImplicit``), and above the floor where one is given; points
farther than ``CUTOFF`` part lengths from the parts give a constant value, so that the
row count is fixed. Unknowns are ordered by sample, so that the KKT system of each QP
is banded in time and solved in time linear in ``n`` (``solvers.sqp.solve_qp``).
"""

import time
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from scipy.spatial.transform import Rotation, Slerp

from assembly.core.state import Constraints
from assembly.dynamics.motion.body import Body
from assembly.solvers.sqp import solve_qp
from energies.implicit import MeshImplicit
from energies.rotations import left_jacobian, log, point_jacobian, retract, skew
from energies.tolerances import (
    DAMPING_FLOOR,
    DIAGONAL_FLOOR,
    INITIAL_DAMPING,
    MERIT_SLACK,
    MULTIPLIER_SIGN,
    PATH_REGULARIZATION,
    PATH_STEP_TOLERANCE,
    PENALTY_MARGIN,
)

CUTOFF = 0.5  # part lengths: beyond, a surface point is far from every part in place


@dataclass
class Path:
    """A part's poses ``rotations (n, 3, 3)``, ``translations (n, 3)`` and the forces and
    torques ``(n - 2, 3)`` at the interior samples."""

    rotations: np.ndarray
    translations: np.ndarray
    forces: np.ndarray
    torques: np.ndarray


@dataclass
class Solved:
    """A solved path: the ``Path``, its effort, the smallest clearance on the samples,
    iterations and whether the stopping rule held."""

    path: Path
    effort: float
    clearance: float
    iterations: int
    converged: bool


def eased(start: np.ndarray, end: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The straight rest-to-rest path: ``(rotations (n, 3, 3), translations (n, 3))`` from
    ``start`` to ``end`` (4x4), translation along the line and rotation by slerp, with the
    smooth-step profile ``3u^2 - 2u^3``; samples 0, 1 at the start and ``n-2, n-1`` at the end."""
    u = np.clip((np.arange(n) - 1.0) / max(n - 3, 1), 0.0, 1.0)
    s = 3.0 * u**2 - 2.0 * u**3
    turn = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([start[:3, :3], end[:3, :3]])))
    rotations = turn(s).as_matrix()
    translations = start[:3, 3] + s[:, None] * (end[:3, 3] - start[:3, 3])
    return rotations, translations


class PathProblem:
    """The spacetime problem of one part's path.

    Parameters
    ----------
    body : ``body.Body``
    start, end : (4, 4) ``world_from_part`` at rest at both ends.
    duration : seconds; ``samples`` poses ``n >= 5``.
    obstacles : a ``MeshImplicit`` of the parts in place (world frame), or ``None``.
    margin : clearance to keep, mm.
    floor : the height (world z, mm) that every surface sample keeps above, or ``None``.

    The unknowns are the free samples' pose increments, 6 a sample in time order; the
    forces and torques are eliminated, each the one its dynamics row gives from the
    poses, so that the effort is a sum of squares of the poses' residuals ``r =
    (sqrt(h) f_i, sqrt(h) tau_i / L)``.
    """

    def __init__(
        self,
        body: Body,
        start: npt.ArrayLike,
        end: npt.ArrayLike,
        duration: float,
        samples: int,
        obstacles: MeshImplicit | None = None,
        margin: float = 0.0,
        floor: float | None = None,
    ) -> None:
        if samples < 5:
            raise ValueError("a path needs at least 5 samples")
        self.body, self.obstacles, self.margin = body, obstacles, float(margin)
        self.floor = None if floor is None else float(floor)
        if obstacles is not None:
            self.obstacle_bounds = (obstacles.vertices.min(axis=0), obstacles.vertices.max(axis=0))
        self.n = int(samples)
        self.h = duration / (self.n - 1)
        self.start, self.end = np.asarray(start, float), np.asarray(end, float)
        self.free = np.arange(2, self.n - 2)  # samples whose pose is unknown
        self.size = 6 * len(self.free)
        self.pose_column = np.full(self.n, -1, dtype=np.int64)
        self.pose_column[self.free] = 6 * np.arange(len(self.free))
        scale = np.ones(self.size).reshape(-1, 6)
        scale[:, :3] = body.length
        self.scale = scale.ravel()
        self.weights = np.sqrt(self.h) * np.tile([1, 1, 1, 0, 0, 0], self.n - 2).astype(float)
        self.weights += np.sqrt(self.h) / body.length * np.tile([0, 0, 0, 1, 1, 1], self.n - 2)

    # paths

    def path(self, rotations: np.ndarray, translations: np.ndarray) -> Path:
        """A ``Path`` of poses, with the forces and torques they need."""
        path = Path(rotations, translations, None, None)
        forces, torques = self.dynamics(path)[0]
        path.forces, path.torques = forces, torques
        return path

    def straight(self) -> Path:
        """The eased straight path."""
        return self.path(*eased(self.start, self.end, self.n))

    def moved(self, path: Path, step: np.ndarray) -> Path:
        """The path moved by an increment ``(size,)``."""
        rotations, translations = path.rotations.copy(), path.translations.copy()
        rotations[self.free], translations[self.free] = retract(
            path.rotations[self.free], path.translations[self.free], step.reshape(-1, 6)
        )
        return self.path(rotations, translations)

    def effort(self, path: Path) -> float:
        """``h sum(|f|^2 + |tau|^2 / L^2)``."""
        return float(
            self.h * (np.sum(path.forces**2) + np.sum(path.torques**2) / self.body.length**2)
        )

    def residual(
        self, path: Path, jacobian: bool = False
    ) -> tuple[np.ndarray, sp.csr_matrix | None]:
        """The effort's residual ``(6 (n - 2),)`` (``|r|^2`` is the effort) and its Jacobian."""
        (forces, torques), matrix = self.dynamics(path, jacobian)
        r = self.weights * np.concatenate([forces, torques], axis=1).ravel()
        return r, (None if matrix is None else sp.diags(self.weights) @ matrix)

    # dynamics

    def _momenta(self, path):
        """Per step ``j = 0..n-2``: ``Q_j = R_{j+1} R_j^T``, ``phi_j = Log(Q_j)``, the world
        inertia ``I_j``, the momentum ``L_j`` and ``J_l(phi_j)^-1``."""
        r = path.rotations
        q = r[1:] @ np.swapaxes(r[:-1], 1, 2)
        phi = log(q)
        inertia = r[:-1] @ self.body.inertia @ np.swapaxes(r[:-1], 1, 2)
        momentum = np.einsum("jab,jb->ja", inertia, phi) / self.h
        return q, phi, inertia, momentum, np.linalg.inv(left_jacobian(phi))

    def dynamics(
        self, path: Path, jacobian: bool = False
    ) -> tuple[tuple[np.ndarray, np.ndarray], sp.csr_matrix | None]:
        """``(forces, torques)``, each ``(n - 2, 3)``, that the poses need at the interior
        samples and, with ``jacobian``, their sparse Jacobian ``(6 (n - 2), size)`` (rows
        per sample: force then torque)."""
        n, h, m = self.n, self.h, self.body.mass
        offsets = np.einsum("iab,b->ia", path.rotations, self.body.com)
        centres = offsets + path.translations
        forces = m * (centres[2:] - 2.0 * centres[1:-1] + centres[:-2]) / h**2
        q, phi, inertia, momentum, inverse = self._momenta(path)
        torques = (momentum[1:] - momentum[:-1]) / h
        if not jacobian:
            return (forces, torques), None
        rows, cols, data = [], [], []

        def add(row_first, sample, block):
            """Blocks ``(k, 3, 6)`` at rows ``row_first (k,)`` for the poses of ``sample (k,)``."""
            column = self.pose_column[sample]
            keep = column >= 0
            k = int(keep.sum())
            r = np.broadcast_to(row_first[keep, None, None] + np.arange(3)[:, None], (k, 3, 6))
            c = np.broadcast_to(column[keep, None, None] + np.arange(6), (k, 3, 6))
            rows.append(r.ravel())
            cols.append(c.ravel())
            data.append(block[keep].ravel())

        interior = np.arange(1, n - 1)
        first = 6 * (interior - 1)
        point = point_jacobian(offsets)  # (n, 3, 6) of the centres
        for shift, weight in ((-1, 1.0), (0, -2.0), (1, 1.0)):
            add(first, interior + shift, m * weight / h**2 * point[interior + shift])
        # momentum of step j: d/d(w_j) and d/d(w_{j+1}) (rotation columns only)
        own = (-skew(np.einsum("jab,jb->ja", inertia, phi)) + inertia @ skew(phi)) / h
        own = own - inertia @ inverse @ q / h
        ahead = inertia @ inverse / h
        for step_sign, j in ((1.0, interior), (-1.0, interior - 1)):  # L_{i+1/2}, L_{i-1/2}
            for sample, block in ((j, own[j]), (j + 1, ahead[j])):
                full = np.zeros((len(j), 3, 6))
                full[:, :, 3:] = step_sign * block / h
                add(first + 3, sample, full)
        matrix = sp.csr_matrix(
            (np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))),
            shape=(6 * (n - 2), self.size),
        )
        return (forces, torques), matrix

    # clearance

    def clearance(
        self, path: Path, jacobian: bool = False
    ) -> tuple[np.ndarray, sp.csr_matrix | None]:
        """Clearance rows: the signed distance of each surface sample at each unknown pose
        to the parts in place, less ``margin`` (``len(free) K`` rows), then its height
        over the floor, less ``margin``, where there is one; and their Jacobian."""
        r, t = path.rotations[self.free], path.translations[self.free]
        offsets = np.einsum("fab,kb->fka", r, self.body.samples).reshape(-1, 3)
        points = offsets + np.repeat(t, len(self.body.samples), axis=0)
        values, blocks = [], []
        if self.obstacles is not None:
            value, gradient = self._obstacles(points)
            values.append(value)
            blocks.append(gradient)
        if self.floor is not None:
            values.append(points[:, 2] - self.floor - self.margin)
            blocks.append(np.broadcast_to([0.0, 0.0, 1.0], points.shape))
        if not values:
            empty = sp.csr_matrix((0, self.size))
            return np.zeros(0), (empty if jacobian else None)
        value = np.concatenate(values)
        if not jacobian:
            return value, None
        jacobian_points = point_jacobian(offsets)
        rows = [np.einsum("pa,pab->pb", g, jacobian_points) for g in blocks]
        columns = np.tile(np.repeat(self.pose_column[self.free], len(self.body.samples)), len(rows))
        matrix = sp.csr_matrix(
            (
                np.concatenate(rows).ravel(),
                (
                    np.repeat(np.arange(value.size), 6),
                    (columns[:, None] + np.arange(6)).ravel(),
                ),
            ),
            shape=(value.size, self.size),
        )
        return value, matrix

    def _obstacles(self, points):
        """Distances ``(m,)`` of world points to the parts in place less ``margin``, and
        their gradients ``(m, 3)``: constant beyond ``CUTOFF`` part lengths."""
        cutoff = CUTOFF * self.body.length
        value = np.full(len(points), cutoff)
        gradient = np.zeros((len(points), 3))
        low, high = self.obstacle_bounds
        near = np.all((points >= low - cutoff) & (points <= high + cutoff), axis=1)
        if near.any():
            found, direction = self.obstacles.implicit(points[near])
            close = found < cutoff
            value[np.flatnonzero(near)[close]] = found[close]
            gradient[np.flatnonzero(near)[close]] = direction[close]
        return value - self.margin, gradient


def solve_path(
    problem: PathProblem,
    path: Path | None = None,
    max_iterations: int = 100,
    tolerance: float = PATH_STEP_TOLERANCE,
    deadline: float | None = None,
) -> Solved:
    """Minimize the effort of a part's path subject to its clearance.

    Each iteration solves the QP of the Gauss-Newton model of the effort, damped as
    ``newton`` is (``2 (J^T J + lambda D)``, Marquardt's ``D = diag(J^T J)``, ``lambda``
    a quarter after a step the model predicted well and four times after a poor one),
    subject to the linearized clearance, with the banded KKT solve of ``solve_qp``;
    the step is taken where it lowers the L1 merit ``effort + rho |min(0,
    clearance)|_1``, else the damping grows. Converged when no pose moves by more than
    ``tolerance`` part lengths in a step, with the clearance met and no active row
    pulling the wrong way. (A faceted mesh's distance is not smooth where the closest
    facet changes, so that the last steps may shrink linearly there.) Past ``deadline``
    (``time.perf_counter``) no further iteration begins.
    """
    path = problem.straight() if path is None else path
    penalty, converged, iterations, active = 0.0, False, 0, None
    damping = INITIAL_DAMPING

    def merit(candidate):
        clear = problem.clearance(candidate)[0]
        return problem.effort(candidate) + penalty * float(np.maximum(0.0, -clear).sum())

    while iterations < max_iterations:
        if deadline is not None and time.perf_counter() >= deadline:
            break
        iterations += 1
        r, jac = problem.residual(path, jacobian=True)
        clear, clear_jac = problem.clearance(path, jacobian=True)
        normal = (jac.T @ jac).tocsr()
        scaling = np.maximum(normal.diagonal(), DIAGONAL_FLOOR * normal.diagonal().max(initial=1.0))
        constraints = Constraints(np.zeros(0), sp.csr_matrix((0, problem.size)), clear, clear_jac)
        for _ in range(30):
            hessian = 2.0 * (normal + sp.diags(damping * scaling))
            step, _, mu_in, active = solve_qp(
                hessian, 2.0 * (jac.T @ r), constraints, regularization=PATH_REGULARIZATION,
                banded=True, active=active, metric=problem.scale**-2.0,
            )  # fmt: skip
            penalty = max(penalty, 2.0 * np.abs(mu_in).max(initial=0.0) + PENALTY_MARGIN)
            before = merit(path)
            candidate = problem.moved(path, step)
            after = merit(candidate)
            jd = jac @ step
            predicted = before - (problem.effort(path) + 2.0 * r @ jd + jd @ jd)
            predicted += penalty * float(np.maximum(0.0, -clear).sum())
            predicted -= penalty * float(np.maximum(0.0, -(clear + clear_jac @ step)).sum())
            gain = (before - after) / predicted if predicted > 0 else -1.0
            if after <= before + MERIT_SLACK * max(before, 1.0) and np.isfinite(after):
                damping = max(damping / 4.0, DAMPING_FLOOR) if gain > 0.75 else damping
                damping = damping * 4.0 if gain < 0.25 else damping
                break
            damping *= 4.0
        else:
            break
        path = candidate
        settled = mu_in.min(initial=0.0) >= -MULTIPLIER_SIGN * max(
            1.0, np.abs(mu_in).max(initial=0.0)
        )
        moved = np.abs(step.reshape(-1, 6) * [1, 1, 1, *(3 * [problem.body.length])])
        if moved.max(initial=0.0) <= tolerance * problem.body.length and settled:
            converged = True
            break
    clear = problem.clearance(path)[0]
    met = float(np.maximum(0.0, -clear).max(initial=0.0)) <= tolerance * problem.body.length
    return Solved(
        path,
        problem.effort(path),
        float(clear.min(initial=np.inf) + problem.margin),
        iterations,
        converged and met,
    )
