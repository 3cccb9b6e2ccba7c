"""The condensed Newton matrix of a particle's interior point, by its fixed pattern
(``assembly.dynamics.interior_point`` explains it)."""

import numpy as np
import scipy.sparse as sp

from assembly.dynamics.axis_system import DIM
from assembly.dynamics.particle import Layout
from assembly.solvers.banded import BandedLU, BandPattern, kkt_band_order, refined_solve


class ObstacleSystem:
    """The condensed Newton matrix of the interior point, by its fixed pattern.

    Unknowns, in the condensed numbering: the positions ``3 i + axis`` of the samples
    ``i``, then a multiplier per equality row. The matrix is
    ``[[B, A_x^T], [A_x, -A_f A_f^T / 2]]``, with ``B`` the per-sample blocks of
    ``J^T diag(z / s) J`` and ``A_x``, ``A_f`` the equality rows' position and force
    columns.
    """

    def __init__(self, layout: Layout, a_eq: sp.csr_matrix) -> None:
        n = layout.n
        self.n, self.rows = n, a_eq.shape[0]
        x_columns = layout.x_columns(np.arange(n)).ravel()
        self.f_columns = layout.f_columns(np.arange(1, n - 1)).ravel()
        self.a_x = sp.csr_matrix(a_eq[:, x_columns])
        self.a_f = sp.csr_matrix(a_eq[:, self.f_columns])
        size = DIM * n + self.rows
        top = sp.bmat([[None, self.a_x.T], [self.a_x, -0.5 * (self.a_f @ self.a_f.T)]])
        self.fixed = sp.csr_matrix(top, shape=(size, size))
        fixed = sp.coo_matrix(self.fixed)
        block = DIM * np.arange(n)[:, None, None]
        axes = np.arange(DIM)
        block_rows = np.broadcast_to(block + axes[:, None], (n, DIM, DIM)).ravel()
        block_cols = np.broadcast_to(block + axes[None, :], (n, DIM, DIM)).ravel()
        self.pattern = BandPattern(
            size,
            kkt_band_order(self.a_x),
            np.concatenate([fixed.row, block_rows]),
            np.concatenate([fixed.col, block_cols]),
        )
        self.fixed_values = fixed.data
        self.largest = float(np.abs(fixed.data).max(initial=1.0))

    def factor(self, samples, gradients, weights, curvature=None):
        """The factor for the inequality rows at ``samples (q,)`` with position gradients
        ``(q, 3)`` and weights ``z / s (q,)``, with ``curvature (n, 3, 3)`` (the
        Lagrangian's, per sample) added where given; returns ``(factor, blocks (n, 3,
        3))``. Raises ``np.linalg.LinAlgError`` where the matrix is singular."""
        outer = weights[:, None, None] * gradients[:, :, None] * gradients[:, None, :]
        blocks = np.stack(
            [np.bincount(samples, outer[:, a, b], minlength=self.n) for a in range(DIM)
             for b in range(DIM)],
            axis=-1,
        ).reshape(self.n, DIM, DIM)  # fmt: skip
        if curvature is not None:
            blocks = blocks + curvature
        values = np.concatenate([self.fixed_values, blocks.ravel()])
        return BandedLU.from_pattern(self.pattern, values), blocks

    def solve(self, factor, blocks, x_gradient, f_gradient, residual):
        """The Newton step ``(dx (n, 3), dphi (n - 2, 3), y (rows,))`` of
        ``min g^T d + d^T H d / 2`` subject to ``A d = -residual``, with ``H`` the forces'
        ``2 I`` and the blocks, and ``g`` the positions' ``x_gradient (n, 3)`` and the
        forces' ``f_gradient (n - 2, 3)``: ``g + H d = A^T y``."""
        g_f = f_gradient.ravel()
        rhs = np.concatenate([-x_gradient.ravel(), -residual + self.a_f @ (g_f / 2.0)])

        def product(vector):
            dx = vector[: DIM * self.n].reshape(self.n, DIM)
            out = self.fixed @ vector
            out[: DIM * self.n] += np.einsum("nab,nb->na", blocks, dx).ravel()
            return out

        largest = max(self.largest, float(np.abs(blocks).max(initial=0.0)))
        solution = refined_solve(factor, product, rhs, largest)
        y = solution[DIM * self.n :]
        dphi = -(g_f + self.a_f.T @ y) / 2.0
        return solution[: DIM * self.n].reshape(self.n, DIM), dphi.reshape(-1, DIM), -y
