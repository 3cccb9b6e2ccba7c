"""The condensed one-axis KKT system of a particle's equality-only problem, written
straight into band storage in time order (``assembly.dynamics.particle`` explains it)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from assembly.dynamics.particle import Particle

DIM = 3  # the dimension of a particle's space


class AxisSystem:
    """The condensed one-axis KKT system of an equality-only problem, by its structure.

    Unknowns: ``x_0..x_{n-1}``, then the dynamics multipliers ``y_1..y_{n-2}``, then a
    multiplier ``z_j`` per position and velocity constraint; ``rhs (size, 3)``.
    """

    def __init__(self, problem: Particle) -> None:
        n, h = problem.samples, problem.step
        self.n = n
        g = np.asarray(problem.gravity, dtype=float)
        # each constraint: the sample it ends at, whether it is a velocity, its value
        ends, velocity, values = [], [], []
        for t, value in problem.positions:
            ends.append(problem.index(t))
            velocity.append(False)
            values.append(np.asarray(value, dtype=float))
        for t, value in problem.velocities:
            ends.append(max(problem.index(t), 1))
            velocity.append(True)
            values.append(h * np.asarray(value, dtype=float))
        self.ends = np.array(ends, dtype=np.int64)
        self.velocity = np.array(velocity, dtype=bool)
        self.size = 2 * n - 2 + len(ends)
        self.rhs = np.zeros((self.size, DIM))
        self.rhs[n : 2 * n - 2] = h * h * g
        if ends:
            self.rhs[2 * n - 2 :] = values

    def determined(self) -> bool:
        """Whether the matrix is nonsingular: no constraint repeats, and together they fix
        a straight path ``a + b i`` (on which the force, the only cost, vanishes)."""
        rows = np.column_stack([~self.velocity, np.where(self.velocity, 1, self.ends)])
        repeated = len(np.unique(np.column_stack([self.ends, self.velocity]), axis=0)) < len(rows)
        return not repeated and np.linalg.matrix_rank(rows.astype(float)) == 2

    def order(self) -> np.ndarray:
        """Time order: each multiplier after the sample at the middle of its row."""
        n = self.n
        middle = np.concatenate(
            [np.arange(n), np.arange(1, n - 1), self.ends - 0.5 * self.velocity]
        )
        return np.argsort(middle, kind="stable")

    def entries(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Families ``(rows, cols, values)`` of both triangles of the matrix."""
        n = self.n
        interior = np.arange(1, n - 1)
        y = n + interior - 1
        z = 2 * n - 2 + np.arange(len(self.ends))
        lower = [(y, interior + o, np.full(n - 2, c)) for o, c in ((-1, 1.0), (0, -2.0), (1, 1.0))]
        lower.append((z, self.ends, np.ones(len(z))))
        lower.append(
            (z[self.velocity], self.ends[self.velocity] - 1, -np.ones(self.velocity.sum()))
        )
        upper = [(cols, rows, values) for rows, cols, values in lower]
        return [*lower, *upper, (y, y, np.full(n - 2, -0.5))]

    def product(self, solution: np.ndarray) -> np.ndarray:
        """The matrix times ``solution (size, 3)``."""
        n = self.n
        x, y, z = solution[:n], solution[n : 2 * n - 2], solution[2 * n - 2 :]
        out = np.empty_like(solution)
        padded = np.zeros((n + 2, DIM))
        padded[2:n] = y  # y_i sits at padded[i + 1]
        out[:n] = padded[2:] - 2 * padded[1:-1] + padded[:-2]  # D^T y
        np.add.at(out, self.ends, z)
        np.add.at(out, self.ends[self.velocity] - 1, -z[self.velocity])
        out[n : 2 * n - 2] = x[2:] - 2 * x[1:-1] + x[:-2] - y / 2.0
        out[2 * n - 2 :] = self.constraint_rows(x)
        return out

    def constraint_rows(self, x: np.ndarray) -> np.ndarray:
        """``C x (constraints, 3)``: positions, and velocities times ``h``, at ``x (n, 3)``."""
        previous = np.where(self.velocity[:, None], x[np.maximum(self.ends - 1, 0)], 0.0)
        return x[self.ends] - previous
