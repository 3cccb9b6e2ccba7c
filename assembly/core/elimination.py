"""The leaf-first elimination of ``A = J^T J``: the graph of parts that constraints join, the
unknowns ordered from the leaves to the world, and the factorization whose small pivots
are the freedoms (``assembly.core.analysis`` explains the method)."""

from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse import csgraph

from assembly.core.problem import Problem
from energies.rotations import POSE_SIZE
from energies.tolerances import LOCAL_TOLERANCE, PIVOT_LIFT, TINY


class NotFactored(RuntimeError):
    """The factorization took a pivot off the diagonal, so its pivots cannot be read."""


def instance_parts(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """``(a, b)``, each ``(K,)``: the free-part block of each side of every instance, in
    row order; ``-1`` for the world or a fixed part, and for a missing second side."""
    free = np.full(problem.world + 1, -1, dtype=np.int64)
    free[problem.free_parts] = np.arange(len(problem.free_parts))
    free = free[problem.frame_part]  # by frame: an end frame's is its part's
    sides: list[list[np.ndarray]] = [[], []]
    for binding in problem.bindings:
        m = binding.term.count
        for k in range(2):
            side = binding.sides[k] if k < len(binding.sides) else problem.world
            sides[k].append(free[np.broadcast_to(side, (m,))])
    which, instance = problem.instances()
    offsets = np.cumsum([0] + [b.term.count for b in problem.bindings])[:-1]
    index = offsets[which] + instance if which.size else np.zeros(0, dtype=np.int64)
    return tuple(np.concatenate(k or [np.zeros(0, np.int64)])[index] for k in sides)


def _part_graph(problem, parts, count=None):
    """Edges ``(heads, tails)`` between free-part blocks (the world is block ``F``) of the
    first ``count`` instances, for ``scipy.sparse.csgraph``."""
    world = len(problem.free_parts)
    a, b = (side[:count] for side in parts)
    both = (a >= 0) & (b >= 0)
    anchored = np.unique(np.concatenate([a[(a >= 0) & (b < 0)], b[(b >= 0) & (a < 0)]]))
    heads = np.concatenate([a[both], np.full(anchored.size, world)])
    tails = np.concatenate([b[both], anchored])
    return heads, tails


def world_depth(problem: Problem, parts: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """``(F,)`` graph distance of each free part from the world (fixed parts and world
    targets) through the constraints; ``inf`` where no chain of constraints reaches."""
    parts = instance_parts(problem) if parts is None else parts
    blocks = len(problem.free_parts)
    heads, tails = _part_graph(problem, parts)
    graph = sp.coo_matrix((np.ones(heads.size), (heads, tails)), shape=(blocks + 1,) * 2)
    return csgraph.dijkstra(graph, directed=False, indices=blocks, unweighted=True)[:blocks]


def unconnected(problem: Problem) -> list[str]:
    """Names of the free parts that no chain of constraints ties to the world (a fixed
    part or a world target); where there is neither, of those no constraint names."""
    parts = instance_parts(problem)
    loose = ~np.isfinite(world_depth(problem, parts))
    a, b = parts
    grounded = len(problem.free_parts) < len(problem.names) or bool(np.any((a >= 0) & (b < 0)))
    if not grounded:
        named = np.concatenate(parts)
        loose[named[named >= 0]] = False
    return [problem.names[problem.free_parts[k]] for k in np.flatnonzero(loose)]


def elimination_order(
    problem: Problem, parts: tuple[np.ndarray, np.ndarray], count: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Unknowns in leaf-first order ``(n,)`` for the first ``count`` instances (all by
    default) whose free-part blocks are ``parts = instance_parts(problem)``: surface
    and part parameters, then pose blocks by falling graph distance from the world; and where
    each block starts in that order."""
    blocks = len(problem.free_parts)
    world = blocks
    heads, tails = _part_graph(problem, parts, count)
    graph = sp.coo_matrix((np.ones(heads.size), (heads, tails)), shape=(blocks + 1,) * 2)
    _, component = csgraph.connected_components(graph, directed=False)
    first = np.unique(component, return_index=True)[1]
    roots = first[np.arange(first.size) != component[world]]
    graph = sp.coo_matrix(
        (
            np.ones(heads.size + roots.size),
            (np.concatenate([heads, np.full(roots.size, world)]), np.concatenate([tails, roots])),
        ),
        shape=(blocks + 1,) * 2,
    )
    depth = csgraph.dijkstra(graph, directed=False, indices=world, unweighted=True)[:blocks]
    ranked = np.argsort(-depth, kind="stable")
    poses = (POSE_SIZE * ranked[:, None] + np.arange(POSE_SIZE)).ravel()
    rest = problem.block_sizes()[blocks:]  # uv pairs and parameter blocks
    starts = np.concatenate([np.cumsum(rest) - rest, rest.sum() + POSE_SIZE * np.arange(blocks)])
    return np.concatenate([np.arange(problem.pose_size, problem.size), poses]), starts


def factor(
    normal: sp.spmatrix, order: np.ndarray, block_starts: np.ndarray
) -> tuple[Any, np.ndarray]:
    """``(factor, free)``: SuperLU of ``normal`` in ``order`` with diagonal pivots, and the
    unknowns (in ``order``'s positions) whose pivots are free: below ``LOCAL_TOLERANCE``
    times the largest diagonal entry of their block (a part's pose, a ``(u, v)``), which
    begin at ``block_starts`` in that order."""
    permuted = normal[order][:, order].tocsc()
    diagonal = permuted.diagonal()
    sizes = np.diff(np.append(block_starts, diagonal.size))
    reference = np.repeat(np.maximum.reduceat(diagonal, block_starts), sizes)
    tiny = PIVOT_LIFT * max(float(diagonal.max(initial=0.0)), TINY)
    floor = np.where(reference > 0, PIVOT_LIFT * reference, tiny)  # keeps pivots off zero
    lifted = (permuted + sp.diags(floor)).tocsc()
    lu = spla.splu(
        lifted, permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
    )
    identity = np.arange(diagonal.size)
    if not (np.array_equal(lu.perm_r, identity) and np.array_equal(lu.perm_c, identity)):
        raise NotFactored("the factorization pivoted off the diagonal")
    pivots = lu.U.diagonal() - floor
    return lu, pivots <= LOCAL_TOLERANCE * np.maximum(reference, floor)


def nullity(normal: sp.spmatrix, order: np.ndarray, block_starts: np.ndarray) -> int:
    """Number of free unknowns of the symmetric PSD ``normal`` eliminated in ``order``."""
    if normal.shape[0] == 0:
        return 0
    return int(np.count_nonzero(factor(normal, order, block_starts)[1]))


def null_vectors(
    lu: Any, free: np.ndarray, order: np.ndarray, count: int, rng: np.random.Generator
) -> np.ndarray:
    """``(n, count)`` random null vectors, by back substitution with the free pivots set.

    Solves ``U' x = b`` where ``U' = D L^T`` has the rows of free pivots replaced by
    unit rows and ``b`` is random there and zero elsewhere, then undoes ``order``.
    """
    upper = lu.U.tocsr()
    kept = sp.diags((~free).astype(float)) @ upper + sp.diags(free.astype(float))
    rhs = np.zeros((free.size, count))
    rhs[free] = rng.normal(size=(int(free.sum()), count))
    solved = spla.spsolve_triangular(kept.tocsr(), rhs, lower=False)
    out = np.empty_like(solved)
    out[order] = solved
    return out
