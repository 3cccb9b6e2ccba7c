"""LU factorization of a sparse matrix that is banded in a known order (LAPACK gbtrf).

A sparse LU (SuperLU) spends most of its time choosing an ordering and managing fill.
When the caller knows an order in which the matrix is banded, as for a KKT system whose
unknowns and constraint rows are ordered by time, LAPACK's band LU with partial
pivoting costs ``O(N kl (kl + ku))`` with no analysis at all.
"""

from collections.abc import Callable, Sequence
from typing import Protocol, Self

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from scipy.linalg import lapack

MAX_BANDWIDTH = 64  # wider than this, a sparse LU is the better tool


class Factor(Protocol):
    """A factorization of a square matrix: SuperLU's, or ``BandedLU``."""

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """The solution ``(N,)`` or ``(N, k)`` for a right-hand side of that shape."""
        ...


class NotBanded(ValueError):
    """The matrix is wider than ``MAX_BANDWIDTH`` in the given order."""


class BandedLU:
    """``P A P^T = L U`` for a square sparse ``A (N, N)`` banded under the permutation ``order``.

    ``order[k]`` is the row and column of ``A`` that comes k-th. Raises ``NotBanded``
    when the half-bandwidth in that order is above ``MAX_BANDWIDTH``, and
    ``np.linalg.LinAlgError`` when ``A`` is exactly singular.
    """

    def __init__(self, matrix: sp.spmatrix, order: npt.ArrayLike) -> None:
        matrix = sp.coo_matrix(matrix)
        self._start(matrix.shape[0], order)
        cols = self.position[matrix.col]
        offsets = self.position[matrix.row] - cols  # i - j
        self._set_width(offsets.max(initial=0), -offsets.min(initial=0))
        # bincount sums duplicates
        offsets += self.lower + self.upper + self.height * cols
        band = np.bincount(offsets, weights=matrix.data, minlength=self.height * self.size)
        self._factor(band.reshape(self.size, self.height).T)  # Fortran order, as gbtrf keeps it

    @classmethod
    def from_entries(
        cls,
        size: int,
        order: npt.ArrayLike,
        entries: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
    ) -> Self:
        """The factor of the ``(size, size)`` matrix given as families ``(rows, cols, values)``.

        Entries of different families add up; within a family no ``(row, col)`` repeats.
        The families are placed one at a time, so that no copy of the whole matrix is
        made besides its band.
        """
        self = cls.__new__(cls)
        self._start(size, order)
        spans = [self.position[r] - self.position[c] for r, c, _ in entries]
        self._set_width(
            max(int(s.max(initial=0)) for s in spans), max(int(-s.min(initial=0)) for s in spans)
        )
        band = np.zeros((self.height, size), order="F")
        for (_, cols, values), span in zip(entries, spans, strict=True):
            column = self.position[cols]
            band[self.lower + self.upper + span, column] += values
        self._factor(band)
        return self

    def _start(self, size, order):
        self.size = size
        self.order = np.asarray(order)
        self.position = np.empty(size, dtype=np.int64)
        self.position[self.order] = np.arange(size)

    def _set_width(self, lower, upper):
        self.lower, self.upper = int(max(lower, 0)), int(max(upper, 0))
        if max(self.lower, self.upper) > MAX_BANDWIDTH:
            raise NotBanded(f"half-bandwidth {max(self.lower, self.upper)} in the given order")
        # gbtrf's storage: A[i, j] at band[lower + upper + i - j, j], with ``lower`` spare
        # rows on top for the fill that pivoting brings
        self.height = 2 * self.lower + self.upper + 1

    def _factor(self, band):
        self.factor, self.pivots, info = lapack.dgbtrf(
            band, self.lower, self.upper, overwrite_ab=True
        )
        if info != 0:
            raise np.linalg.LinAlgError(f"exactly singular at pivot {info}")

    def solve(self, rhs: npt.ArrayLike) -> np.ndarray:
        """``A^{-1} rhs`` for ``rhs (N,)`` or ``(N, k)``."""
        rhs = np.asarray(rhs, dtype=float)
        permuted = np.asfortranarray(rhs[self.order].reshape(rhs.shape[0], -1))
        solution, _ = lapack.dgbtrs(
            self.factor, self.lower, self.upper, permuted, self.pivots, overwrite_b=True
        )
        return solution[self.position].reshape(rhs.shape)


def refined_solve(
    factor: Factor, product: Callable[[np.ndarray], np.ndarray], rhs: np.ndarray, largest: float
) -> np.ndarray:
    """``factor.solve(rhs)`` and one step of iterative refinement, where it is needed.

    ``product(x)`` is the matrix times ``x`` and ``largest`` its largest entry; the step
    is taken when the residual is above round-off, that is, the normwise backward error
    above ``64 eps``. Raises ``np.linalg.LinAlgError`` on a non-finite solution (a
    numerically singular matrix).
    """
    solution = factor.solve(rhs)
    if not np.all(np.isfinite(solution)):
        raise np.linalg.LinAlgError("the matrix is numerically singular")
    residual = rhs - product(solution)
    scale = largest * np.abs(solution).max(initial=0.0) + np.abs(rhs).max(initial=0.0)
    if np.abs(residual).max(initial=0.0) > 64 * np.finfo(float).eps * scale:
        solution = solution + factor.solve(residual)
    return solution
