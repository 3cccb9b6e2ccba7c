"""Diagnostics at a state: freedoms left per part, redundant and conflicting constraints.

All of it comes from the stacked, unweighted constraint Jacobian ``J`` (soft and hard
rows, inequalities where violated), its translation columns scaled by the size of
their part so that lengths and angles weigh alike. Up to ``DENSE_LIMIT`` unknowns a
dense SVD of ``J`` decides the ranks, with the redundant constraints found one by one
against the span of those before them. Above it, so that an assembly of 100,000 parts
is analysed in seconds, sparse factorizations of ``A = J^T J`` do:

- **The elimination.** ``A`` is factored as ``L D L^T`` (SuperLU, diagonal pivots)
  with the unknowns in *leaf-first* order: surface parameters and part parameters
  (lengths, angles) first, then the parts by
  falling distance, in the graph of parts that constraints join, from the world (the
  fixed parts; a floating group from one of its parts). A part is then eliminated
  before the part it hangs from, so that its pivots measure what its own constraints
  hold, given its neighbours, and do not fade along a long chain as a global
  threshold on singular values would. An unknown is **free** where its pivot is below
  ``LOCAL_TOLERANCE`` times its diagonal entry of ``A``; the freedoms in all are the
  free pivots.
- **Freedoms per part.** Random null vectors of ``A``, by back substitution through
  ``L^T`` with random values at the free pivots: their rows of a part span the motions
  that part can make (the others moving as they must); more vectors than a part has
  unknowns find that span with probability one. Rotations are told from translations
  and described by axes through points, in the world frame.
- **Redundant constraints**: those whose rows lie in the span of the rows of the
  constraints before them, in row order. Only a constraint all of whose unknowns
  earlier constraints already touch can be one (``candidates``): in a chain or a tree
  listed from its root, none is. Each constraint's own rank comes from its own rows;
  the rank deficit ``sum of own ranks - rank(J)`` of a row prefix grows by a
  constraint's own rank where it is redundant, and by less where it overlaps earlier
  ones partially (a mate whose axes are not yet opposed has six independent rows, of
  which its neighbours share one). The prefix deficits are bisected around the
  candidates, a factorization per step, at most ``SEARCH_LIMIT`` of them; a search that
  stops there says so.
- **Conflicting constraints**: those the state leaves unsatisfied.
"""

import functools
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from assembly.core.elimination import (
    elimination_order,
    factor,
    instance_parts,
    null_vectors,
    world_depth,
)
from assembly.core.problem import Problem
from assembly.core.redundancy import SEARCH_LIMIT, dense_redundant, redundant_instances
from assembly.core.state import State
from energies.rotations import POSE_SIZE
from energies.tolerances import (
    DEFAULT_TOLERANCE,
    DENSE_TOLERANCE,
    PART_RANK_TOLERANCE,
    READABLE_AXIS,
    ROTATION_TOLERANCE,
    SHOWN_ZERO,
    TINY,
    residual_limit,
)

PROBES = 10  # random null vectors at least; more than the 6 unknowns of a pose
MAX_PROBES = 128  # null vectors at most: beyond these freedoms, parts' counts may not add up
DENSE_LIMIT = 2000  # unknowns: up to here a dense SVD of J decides


@dataclass(frozen=True)
class Rotation:
    """An instantaneous rotation about ``axis (3,)`` through ``point (3,)`` (world frame)."""

    axis: np.ndarray
    point: np.ndarray


@dataclass
class PartFreedom:
    """Freedoms one part has left: pure translations and rotations, in world axes."""

    part: str
    translations: list[np.ndarray] = field(default_factory=list)  # unit (3,) directions
    rotations: list[Rotation] = field(default_factory=list)

    @property
    def count(self) -> int:
        """Number of freedoms left."""
        return len(self.translations) + len(self.rotations)

    def describe(self) -> str:
        """One line: the part's freedoms, axes and points in world coordinates."""
        if not self.count:
            return f"{self.part}: fixed in place"
        words = []
        if self.rotations:
            axes = "; ".join(
                f"about {_vector(r.axis)} through {_vector(r.point)}" for r in self.rotations
            )
            words.append(
                f"{len(self.rotations)} rotation{'s' * (len(self.rotations) > 1)} ({axes})"
            )
        if self.translations:
            along = "; ".join(_vector(t) for t in self.translations)
            words.append(
                f"{len(self.translations)} translation{'s' * (len(self.translations) > 1)} "
                f"(along {along})"
            )
        return f"{self.part}: {self.count} free: " + ", ".join(words)


@dataclass(frozen=True)
class Finding:
    """A constraint named by the label of its term, its binding and its instance index."""

    label: str
    binding: int
    instance: int
    residual: float = 0.0


@dataclass(frozen=True)
class Freedoms:
    """Freedoms of ``F`` free parts as arrays, world frame.

    ``translations (F, 3, 3)`` holds ``translation_count (F,)`` unit directions as
    columns, ``axes`` and ``points (F, 3, 3)`` the axis and a point of each of
    ``rotation_count (F,)`` rotations.
    """

    names: list[str]
    translations: np.ndarray
    translation_count: np.ndarray
    axes: np.ndarray
    points: np.ndarray
    rotation_count: np.ndarray

    @property
    def counts(self) -> np.ndarray:
        """``(F,)`` freedoms of each free part."""
        return self.translation_count + self.rotation_count

    def part(self, k: int) -> PartFreedom:
        """The ``PartFreedom`` of free part ``k``."""
        return PartFreedom(
            self.names[k],
            [self.translations[k, :, j] for j in range(self.translation_count[k])],
            [
                Rotation(self.axes[k, :, j], self.points[k, :, j])
                for j in range(self.rotation_count[k])
            ],
        )


@dataclass
class Diagnosis:
    dof: int  # freedoms of all unknowns, sliding surface parameters included
    freedoms: Freedoms  # of every free part
    redundant: list[Finding]  # constraints implied by the ones before them
    conflicting: list[Finding]  # constraints the state leaves unsatisfied
    redundancy_complete: bool = True  # False: the search for redundant ones stopped early
    parameters: list[str] = field(default_factory=list)  # free parameters left free
    parameter_dof: int = 0  # freedoms that change a part parameter

    @functools.cached_property
    def parts(self) -> list[PartFreedom]:
        """``PartFreedom`` of every free part, in part order."""
        return [self.freedoms.part(k) for k in range(len(self.freedoms.names))]

    def describe(self) -> str:
        """The diagnosis as text, one line per finding."""
        lines = [f"{self.dof} degree{'s' * (self.dof != 1)} of freedom left"]
        if self.parameters:
            lines.append(f"  parameters: {self.parameter_dof} free ({', '.join(self.parameters)})")
        lines += [f"  {p.describe()}" for p in self.parts if p.count]
        lines += [f"  redundant: {f.label}[{f.instance}]" for f in self.redundant]
        if not self.redundancy_complete:
            lines.append(f"  redundant: search stopped after {SEARCH_LIMIT} factorizations")
        lines += [
            f"  conflicting: {f.label}[{f.instance}] (residual {f.residual:.3g})"
            for f in self.conflicting
        ]
        return "\n".join(lines)


def _vector(v):
    x, y, z = (0.0 if abs(c) < SHOWN_ZERO else c for c in v.tolist())
    return f"({x:.3g}, {y:.3g}, {z:.3g})"


def _scaled_rows(problem, state):
    values, jacobian, owner = problem.rows(state)
    scale = problem.variable_scale()
    return (jacobian @ sp.diags(scale)).tocsr(), owner, scale


def _span(vectors, tolerance):
    """Orthonormal bases ``(F, d, d)`` (columns) of the spans of ``vectors (F, d, k)`` and
    their ranks ``(F,)`` (singular values above ``tolerance``, from the eigenvalues of
    the ``d x d`` Gram matrices); columns beyond the rank are zero."""
    eigenvalues, u = np.linalg.eigh(vectors @ np.swapaxes(vectors, 1, 2))
    eigenvalues, u = eigenvalues[:, ::-1], u[:, :, ::-1]  # largest first
    rank = np.sum(eigenvalues > tolerance**2, axis=1)
    keep = np.arange(u.shape[2])[None, :] < rank[:, None]
    return u * keep[:, None, :], rank


def _readable(basis, rank):
    """The same spans with the world axes' projections as bases, in x, y, z order.

    ``basis (F, 3, r)`` orthonormal columns (zero beyond ``rank``); returns ``(F, 3, 3)``.
    """
    projector = basis @ np.swapaxes(basis, 1, 2)
    out = np.zeros(projector.shape)
    count = np.zeros(len(basis), dtype=np.int64)
    rows = np.arange(len(basis))
    for axis in range(3):
        v = projector[:, :, axis]
        v = v - np.einsum("fij,fj->fi", out, np.einsum("fji,fj->fi", out, v))
        length = np.linalg.norm(v, axis=1)
        keep = (length > READABLE_AXIS) & (count < rank)
        out[rows[keep], :, count[keep]] = v[keep] / length[keep, None]
        count += keep
    return out


def part_freedoms(
    problem: Problem, state: State, probes: np.ndarray, scale: np.ndarray, spanned: bool = False
) -> Freedoms:
    """``Freedoms`` of the free parts from null-space probes ``(n, k)`` in scaled unknowns.

    ``spanned``: the probes are orthonormal columns that span the null space (at most
    ``MAX_PROBES`` freedoms), less the freedoms that change parameters
    (``parameter_freedoms``).
    Each freedom is counted once, at the first part that it moves in the order of the
    parts' distance from the world (fixed parts and world targets) through the
    constraints: a part's freedoms are the motions left to it while the parts nearer the
    world are held, so that the counts add up to the freedoms of all poses (a chain that
    turns about one axis counts one rotation, at its part nearest the world; a free roll
    of a mate counts at the part farther out). Where the
    probes span only some freedoms, each part shows all of its own motions, and parts
    that move together each count the freedom they share.
    """
    names = [problem.names[i] for i in problem.free_parts]
    count = len(names)
    blocks = probes[: problem.pose_size].reshape(count, POSE_SIZE, probes.shape[1])
    if spanned:
        blocks = _first_moved(blocks, np.argsort(world_depth(problem), kind="stable"))
    span, _ = _span(blocks, PART_RANK_TOLERANCE)
    translation, rotation = span[:, :3], span[:, 3:]
    u, s, vt = np.linalg.svd(rotation, full_matrices=True)
    rotation_rank = np.sum(s > ROTATION_TOLERANCE, axis=1)
    free = np.arange(POSE_SIZE)[None, :] >= rotation_rank[:, None]
    coefficients = np.swapaxes(vt, 1, 2) * free[:, None, :]
    sliding, translation_rank = _span(translation @ coefficients, PART_RANK_TOLERANCE)
    directions = _readable(sliding, translation_rank)
    axes = _readable(u * (np.arange(3) < rotation_rank[:, None])[:, None, :], rotation_rank)
    inverse = np.linalg.pinv(rotation, rcond=ROTATION_TOLERANCE)  # (F, 6, 3)
    shifts = translation @ inverse @ axes  # (F, 3, 3): the coupled translation of each axis
    shifts -= directions @ (np.swapaxes(directions, 1, 2) @ shifts)
    shifts -= axes * np.sum(shifts * axes, axis=1, keepdims=True)
    sizes = scale[: problem.pose_size].reshape(count, POSE_SIZE)[:, 0]
    origins = state.translations[problem.free_parts]
    points = origins[:, :, None] + sizes[:, None, None] * np.cross(axes, shifts, axis=1)
    return Freedoms(names, directions, translation_rank, axes, points, rotation_rank)


def parameter_freedoms(
    problem: Problem, probes: np.ndarray, spanned: bool
) -> tuple[list[str], int, np.ndarray]:
    """``(names, count, probes)``: the free parameters that null vectors ``probes (n, k)``
    change, the number of independent freedoms among those changes, and the probes with
    those freedoms taken out where they span the null space (``spanned``; orthonormal
    columns), so that a freedom that changes a parameter is the parameter's and not
    also a part's."""
    rows = probes[problem.parameter_offset :]
    if rows.size == 0:
        return [], 0, probes
    norms = np.linalg.norm(rows, axis=1)
    largest = max(float(np.abs(probes).max(initial=0.0)), TINY)
    moved = np.flatnonzero(norms > PART_RANK_TOLERANCE * largest)
    free = np.flatnonzero(problem.parameter_free)
    names = [problem.parameter_name(free[k]) for k in moved]
    _, singular, vt = np.linalg.svd(rows, full_matrices=False)
    count = int(np.sum(singular > PART_RANK_TOLERANCE * largest))
    if spanned and count:
        basis = vt[:count]
        probes = probes - (probes @ basis.T) @ basis
    return names, count, probes


def _orthonormal(vectors):
    """An orthonormal basis ``(n, r)`` of the span of ``vectors (n, k)``."""
    u, singular, _ = np.linalg.svd(vectors, full_matrices=False)
    return u[:, singular > DENSE_TOLERANCE * max(singular.max(initial=0.0), TINY)]


def _first_moved(blocks, order):
    """Each part's motions ``(F, 6, r)`` with those that move an earlier part removed.

    ``blocks`` hold each part's rows of an orthonormal basis of the null space; ``order
    (F,)`` is the order in which parts take their freedoms. Part by part (only those that
    move at all), the motions of earlier parts are projected out of the coefficients,
    and the part's own new ones join them.
    """
    out = np.zeros_like(blocks)
    held = np.zeros((blocks.shape[2], 0))
    moving = np.abs(blocks).max(axis=(1, 2), initial=0.0) > PART_RANK_TOLERANCE
    for k in order[moving[order]]:
        rest = blocks[k] - (blocks[k] @ held) @ held.T
        _, singular, vt = np.linalg.svd(rest, full_matrices=False)
        new = vt[singular > PART_RANK_TOLERANCE]
        if len(new):
            out[k] = rest
            held = np.hstack([held, new.T])
    return out


def _dense(jacobian, owner, count, rng):
    """``(dof, null vectors (n, PROBES), Redundancy)`` from a dense SVD of ``J``."""
    dense = jacobian.toarray()
    n = dense.shape[1]
    basis = np.eye(n)
    if dense.shape[0]:
        # the full V^T (n, n) is wanted; U only as wide as min(m, n), not (m, m)
        _, singular, vt = np.linalg.svd(dense, full_matrices=dense.shape[0] < n)
        rank = int(np.sum(singular > DENSE_TOLERANCE * max(1.0, singular.max(initial=0.0))))
        basis = vt[rank:].T
    dof = basis.shape[1]
    probes = basis if PROBES <= dof <= MAX_PROBES else basis @ rng.normal(size=(dof, _probes(dof)))
    return dof, probes, dense_redundant(dense, owner, count)


def _probes(dof):
    """How many null vectors to draw: all freedoms up to ``MAX_PROBES``, 4 more to spare."""
    return max(PROBES, min(dof, MAX_PROBES) + 4)


def _sparse(problem, jacobian, owner, count, rng):
    """``(dof, null vectors (n, PROBES), Redundancy)`` from the leaf-first ``LDL^T``."""
    normal = (jacobian.T @ jacobian).tocsc()
    parts = instance_parts(problem)
    order, starts = elimination_order(problem, parts)
    lu, free = factor(normal, order, starts)
    dof = int(np.count_nonzero(free))
    probes = (
        null_vectors(lu, free, order, _probes(dof), rng)
        if dof
        else np.zeros((problem.size, PROBES))
    )
    blocks = problem.column_blocks()
    search = redundant_instances(
        jacobian, owner, count, lambda k: elimination_order(problem, parts, k), blocks, dof
    )
    return dof, probes, search


def diagnose(
    problem: Problem,
    state: State,
    tolerance: float = DEFAULT_TOLERANCE,
    rng: np.random.Generator | None = None,
    dense_limit: int = DENSE_LIMIT,
) -> Diagnosis:
    """Freedoms, redundant and conflicting constraints of a problem at a state.

    ``tolerance`` is the energy below which a constraint counts as satisfied. Up to
    ``dense_limit`` unknowns a dense SVD of the scaled Jacobian decides the ranks (at
    ``DENSE_TOLERANCE`` of its largest singular value), above it the leaf-first
    factorization; both give the per-part freedoms from random null vectors.
    """
    jacobian, owner, scale = _scaled_rows(problem, state)
    which, instance = problem.instances()
    rng = rng or np.random.default_rng(0)
    if problem.size <= dense_limit:
        dof, probes, search = _dense(jacobian, owner, len(which), rng)
    else:
        dof, probes, search = _sparse(problem, jacobian, owner, len(which), rng)
    labels = [b.label for b in problem.bindings]
    redundant = [
        Finding(labels[which[i]], int(which[i]), int(instance[i])) for i in search.instances
    ]
    per_binding = problem.instance_residuals(state)
    offsets = np.cumsum([0] + [r.size for r in per_binding])[:-1]
    flat = np.concatenate(per_binding or [np.zeros(0)])
    residuals = flat[offsets[which] + instance] if which.size else flat
    limit = residual_limit(tolerance)
    worst = np.flatnonzero(residuals > limit)
    worst = worst[np.argsort(-residuals[worst], kind="stable")]
    conflicting = [
        Finding(labels[which[i]], int(which[i]), int(instance[i]), float(residuals[i]))
        for i in worst
    ]
    spanned = dof <= MAX_PROBES
    if spanned:
        probes = _orthonormal(probes)
    parameters, parameter_dof, probes = parameter_freedoms(problem, probes, spanned)
    return Diagnosis(
        dof,
        part_freedoms(problem, state, probes, scale, spanned=spanned),
        redundant,
        conflicting,
        search.complete,
        parameters,
        parameter_dof,
    )
