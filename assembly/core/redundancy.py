"""Redundant constraints: those whose rows lie in the span of the rows of the constraints
before them (``assembly.core.analysis`` explains the search)."""

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from assembly.core.elimination import nullity
from energies.tolerances import DENSE_TOLERANCE, LOCAL_TOLERANCE, TOUCHED_ENTRY

SEARCH_LIMIT = 64  # factorizations the redundancy search may take


def _own_ranks(jacobian, owner, count):
    """Rank ``(K,)`` of each instance's own rows, from the eigenvalues of their Gram
    matrix above ``LOCAL_TOLERANCE`` times its largest."""
    gram = (jacobian @ jacobian.T).tocoo()
    same = owner[gram.row] == owner[gram.col]
    sizes = np.bincount(owner, minlength=count)
    first = np.cumsum(sizes) - sizes
    ranks = np.zeros(count, dtype=np.int64)
    for size in np.unique(sizes[sizes > 0]):
        chosen = np.flatnonzero(sizes == size)
        where = np.full(count, -1)
        where[chosen] = np.arange(chosen.size)
        blocks = np.zeros((chosen.size, size, size))
        keep = same & (where[owner[gram.row]] >= 0)
        i = owner[gram.row[keep]]
        blocks[where[i], gram.row[keep] - first[i], gram.col[keep] - first[i]] = gram.data[keep]
        eigenvalues = np.linalg.eigvalsh(blocks)
        largest = eigenvalues.max(axis=1, keepdims=True)
        ranks[chosen] = np.sum(eigenvalues > LOCAL_TOLERANCE * largest, axis=1) * (
            largest[:, 0] > 0
        )
    return ranks


@dataclass(frozen=True)
class Redundancy:
    """Redundant instances (ascending) and whether the search ended within its limit."""

    instances: list[int]
    complete: bool = True


def candidates(
    jacobian: sp.spmatrix, owner: np.ndarray, count: int, blocks: np.ndarray
) -> np.ndarray:
    """``(K,)`` bool: instances that may lie in the span of those before them.

    No combination of earlier rows reaches an unknown block (a part's pose, a
    ``(u, v)``) that no earlier instance touches, so an instance whose rows touch such a
    block adds rank: the first mate on each part of a chain listed in order, say. A
    block counts as touched where an entry is above ``1e-12`` of its row's largest.
    ``blocks (n,)`` gives each column's block.
    """
    entries = jacobian.tocoo()
    largest = np.zeros(jacobian.shape[0])
    np.maximum.at(largest, entries.row, np.abs(entries.data))
    used = np.abs(entries.data) > TOUCHED_ENTRY * largest[entries.row]
    instance, block = owner[entries.row[used]], blocks[entries.col[used]]
    first = np.full(blocks.max(initial=-1) + 1, count)
    np.minimum.at(first, block, instance)
    fresh = np.zeros(count, dtype=bool)
    fresh[instance[first[block] == instance]] = True
    return ~fresh


def redundant_instances(
    jacobian: sp.csr_matrix,
    owner: np.ndarray,
    count: int,
    ordering: Callable[[int], tuple[np.ndarray, np.ndarray]],
    blocks: np.ndarray,
    nullity_of_all: int | None = None,
) -> Redundancy:
    """Instances whose rows lie in the span of the rows of the instances before them.

    Rows are in instance order; ``ordering(k)`` gives the leaf-first order of the first
    ``k`` instances (``elimination_order``); ``blocks (n,)`` the block of each column;
    ``nullity_of_all``, where known, is that of the whole ``J^T J``.
    """
    if count == 0:
        return Redundancy([])
    own = _own_ranks(jacobian, owner, count)
    possible = candidates(jacobian, owner, count, blocks) & (own > 0)
    total = np.concatenate([[0], np.cumsum(own)])
    ends = np.searchsorted(owner, np.arange(count + 1))  # rows of instances < k: [0, ends[k])
    n = jacobian.shape[1]
    factorizations = [0]

    class Limit(Exception):  # noqa: N818
        pass

    @functools.cache
    def deficit(k):
        if k == count and nullity_of_all is not None:
            return int(total[k] - (n - nullity_of_all))
        if factorizations[0] >= SEARCH_LIMIT:
            raise Limit
        factorizations[0] += 1
        rows = jacobian[: ends[k]]
        return int(total[k] - (n - nullity((rows.T @ rows).tocsc(), *ordering(k))))

    found = []

    def search(low, high):
        between = own[low:high][possible[low:high]]
        if between.size == 0:
            return
        added = deficit(high) - deficit(low)
        if added < between.min():
            return  # no candidate in between can have added no rank at all
        if added == total[high] - total[low]:  # none in between adds any rank
            found.extend(np.flatnonzero(own[low:high] > 0) + low)
            return
        if high == low + 1:
            return
        middle = (low + high) // 2
        search(low, middle)
        search(middle, high)

    try:
        search(0, count)
    except Limit:
        return Redundancy(found, complete=False)
    return Redundancy(found)


def dense_redundant(jacobian: np.ndarray, owner: np.ndarray, count: int) -> Redundancy:
    """Instances whose rows lie in the span of those before them, by a dense SVD each."""
    basis = np.zeros((jacobian.shape[1], 0))
    starts = np.searchsorted(owner, np.arange(count + 1))
    redundant = []
    for instance in range(count):
        rows = jacobian[starts[instance] : starts[instance + 1]]
        scale = np.abs(rows).max(initial=0.0)
        if scale == 0.0:
            continue
        rest = rows.T - basis @ (basis.T @ rows.T)
        u, singular, _ = np.linalg.svd(rest, full_matrices=False)
        new = u[:, singular > DENSE_TOLERANCE * max(1.0, scale)]
        if new.shape[1] == 0:
            redundant.append(instance)
        basis = np.hstack([basis, new])
    return Redundancy(redundant)
