"""LU factorization of a sparse matrix that is banded in a known order (LAPACK gbtrf).

A sparse LU (SuperLU) spends most of its time choosing an ordering and managing fill.
When the caller knows an order in which the matrix is banded, as for a KKT system whose
unknowns and constraint rows are ordered by time, LAPACK's band LU with partial
pivoting costs ``O(N kl (kl + ku))`` with no analysis at all.
"""

from __future__ import annotations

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

    @classmethod
    def from_pattern(cls, pattern: BandPattern, values: np.ndarray) -> Self:
        """The factor of the matrix whose entries ``pattern`` places, with ``values``
        (in the pattern's entry order; repeated entries add up)."""
        self = cls.__new__(cls)
        self.size, self.order, self.position = pattern.size, pattern.order, pattern.position
        self.lower, self.upper, self.height = pattern.lower, pattern.upper, pattern.height
        band = np.bincount(pattern.index, weights=values, minlength=self.height * self.size)
        self._factor(band.reshape(self.size, self.height).T)
        return self

    def _start(self, size, order):
        self.size = size
        self.order, self.position = _positions(size, order)

    def _set_width(self, lower, upper):
        self.lower, self.upper, self.height = _widths(lower, upper)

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


class BandPattern:
    """Where each entry of a fixed sparsity pattern goes in band storage, found once.

    ``rows (k,)`` and ``cols (k,)`` of a square ``(size, size)`` matrix, banded under
    ``order`` (as for ``BandedLU``). A solver whose matrix keeps its pattern and
    changes its values (an interior point's) factors it with ``BandedLU.from_pattern``
    at the cost of one ``bincount`` and ``dgbtrf``. Raises ``NotBanded`` as
    ``BandedLU`` does.
    """

    def __init__(self, size: int, order: npt.ArrayLike, rows: np.ndarray, cols: np.ndarray) -> None:
        self.size = size
        self.order, self.position = _positions(size, order)
        column = self.position[cols]
        span = self.position[rows] - column
        self.lower, self.upper, self.height = _widths(span.max(initial=0), -span.min(initial=0))
        self.index = self.lower + self.upper + span + self.height * column


def kkt_band_order(jacobian: sp.spmatrix) -> np.ndarray:
    """Order ``(n + m,)`` of the unknowns ``(d (n,), mu (m,))`` of a KKT matrix whose
    constraint rows are ``jacobian (m, n)``: each multiplier after the unknown at the
    middle of its row's columns, so that a matrix whose rows each touch a short run of
    unknowns is banded in that order."""
    n, m = jacobian.shape[1], jacobian.shape[0]
    jacobian = sp.csr_matrix(jacobian)
    counts = np.diff(jacobian.indptr)
    starts = np.minimum(jacobian.indptr[:-1], max(jacobian.nnz - 1, 0))
    middle = np.full(m, float(n))  # empty rows go last
    if jacobian.nnz:
        low = np.minimum.reduceat(jacobian.indices, starts)
        high = np.maximum.reduceat(jacobian.indices, starts)
        middle = np.where(counts > 0, (low + high) / 2.0, middle)
    return np.argsort(np.concatenate([np.arange(n, dtype=float), middle]), kind="stable")


def _positions(size, order):
    """``order (size,)`` as an array, and the position in it of each row and column."""
    order = np.asarray(order)
    position = np.empty(size, dtype=np.int64)
    position[order] = np.arange(size)
    return order, position


def _widths(lower, upper):
    """The half-bandwidths, and the height of gbtrf's storage: ``A[i, j]`` sits at
    ``band[lower + upper + i - j, j]``, with ``lower`` spare rows on top for the fill
    that pivoting brings. Raises ``NotBanded`` above ``MAX_BANDWIDTH``."""
    lower, upper = int(max(lower, 0)), int(max(upper, 0))
    if max(lower, upper) > MAX_BANDWIDTH:
        raise NotBanded(f"half-bandwidth {max(lower, upper)} in the given order")
    return lower, upper, 2 * lower + upper + 1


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
