"""COO triplets of Jacobian blocks, stacked into one CSR matrix."""

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp


def block_triplets(
    rows: np.ndarray, cols: npt.ArrayLike, block: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flattened COO entries of a ``(m, k, width)`` block at columns ``cols + 0..width-1``."""
    m, k, width = block.shape
    cols = np.broadcast_to(np.asarray(cols), (m,))
    keep = cols >= 0
    if not keep.any():
        return np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0)
    if not keep.all():
        rows, cols, block = rows[keep], cols[keep], block[keep]
        m = rows.shape[0]
    r = np.broadcast_to(rows[:, :, None], (m, k, width))
    c = np.broadcast_to(cols[:, None, None] + np.arange(width), (m, k, width))
    return r.ravel(), c.ravel(), np.ascontiguousarray(block).ravel()


def stacked_csr(
    triplets: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]], n_rows: int, n_cols: int
) -> sp.csr_matrix:
    """One ``(n_rows, n_cols)`` CSR matrix of ``block_triplets`` entries, duplicates summed."""
    if triplets:
        rows, cols, data = (np.concatenate(parts) for parts in zip(*triplets, strict=True))
    else:
        rows = cols = np.empty(0, np.int64)
        data = np.empty(0)
    return sp.csr_matrix((data, (rows, cols)), shape=(n_rows, n_cols))
