"""LU factorization of a sparse matrix that is banded in a known order (LAPACK gbtrf).

A sparse LU (SuperLU) spends most of its time choosing an ordering and managing fill.
When the caller knows an order in which the matrix is banded, as for a KKT system whose
unknowns and constraint rows are ordered by time, LAPACK's band LU with partial
pivoting costs ``O(N kl (kl + ku))`` with no analysis at all.
"""

import numpy as np
import scipy.sparse as sp
from scipy.linalg import lapack

MAX_BANDWIDTH = 64  # wider than this, a sparse LU is the better tool


class NotBanded(ValueError):
    """The matrix is wider than ``MAX_BANDWIDTH`` in the given order."""


class BandedLU:
    """``P A P^T = L U`` for a square sparse ``A (N, N)`` banded under the permutation ``order``.

    ``order[k]`` is the row and column of ``A`` that comes k-th. Raises ``NotBanded``
    when the half-bandwidth in that order is above ``MAX_BANDWIDTH``, and
    ``np.linalg.LinAlgError`` when ``A`` is exactly singular.
    """

    def __init__(self, matrix, order):
        matrix = sp.coo_matrix(matrix)
        size = matrix.shape[0]
        self.order = np.asarray(order)
        self.position = np.empty(size, dtype=np.int64)
        self.position[self.order] = np.arange(size)
        cols = self.position[matrix.col]
        offsets = self.position[matrix.row] - cols  # i - j
        self.lower = int(max(offsets.max(initial=0), 0))
        self.upper = int(max(-offsets.min(initial=0), 0))
        if max(self.lower, self.upper) > MAX_BANDWIDTH:
            raise NotBanded(f"half-bandwidth {max(self.lower, self.upper)} in the given order")
        # gbtrf's storage: A[i, j] at band[lower + upper + i - j, j], with ``lower`` spare
        # rows on top for the fill that pivoting brings; bincount sums duplicates
        height = 2 * self.lower + self.upper + 1
        offsets += self.lower + self.upper + height * cols
        band = np.bincount(offsets, weights=matrix.data, minlength=height * size)
        band = band.reshape(size, height).T  # Fortran order, as gbtrf keeps it
        self.factor, self.pivots, info = lapack.dgbtrf(
            band, self.lower, self.upper, overwrite_ab=True
        )
        if info != 0:
            raise np.linalg.LinAlgError(f"exactly singular at pivot {info}")

    def solve(self, rhs):
        """``A^{-1} rhs`` for ``rhs (N,)`` or ``(N, k)``."""
        rhs = np.asarray(rhs, dtype=float)
        permuted = np.asfortranarray(rhs[self.order].reshape(rhs.shape[0], -1))
        solution, _ = lapack.dgbtrs(
            self.factor, self.lower, self.upper, permuted, self.pivots, overwrite_b=True
        )
        return solution[self.position].reshape(rhs.shape)
