"""Diagnostics at a state: freedoms left per part, redundant and conflicting constraints.

All of it comes from the stacked, unweighted constraint Jacobian ``J`` (soft and hard
rows, inequalities where violated) with its translation columns scaled by the size of
their part, so that lengths and angles weigh alike, by sparse factorizations only, so
that an assembly of 100,000 parts is analysed in seconds. With ``A = J^T J`` and
``tau = (RANK_TOLERANCE s)^2`` (``s^2`` a bound on the largest eigenvalue of ``A``),
a direction counts as free where its singular value in ``J`` is below
``RANK_TOLERANCE s``:

- **Freedoms in all**: the number of eigenvalues of ``A`` below ``tau``, which by
  Sylvester's law of inertia is the number of negative pivots of the symmetric
  factorization ``A - tau I = L D L^T`` (SuperLU, diagonal pivots in a fill-reducing
  order; checked by the residual of a solve).
- **Freedoms per part**: random vectors filtered towards the null space by four
  solves with ``A + mu I`` (``mu = tau / 100``; each keeps a null direction whole and
  shrinks one with ``lambda >= tau`` a hundredfold). Their rows of a part span the
  motions that part can make (with the others moving as they must); a few more vectors
  than a part has unknowns find that span with probability one. Rotations are told
  from translations and described by axes through points, in the world frame.
- **Redundant constraints**: those whose rows lie in the span of the rows of the
  constraints before them, in row order. Each constraint's own rank comes from its own
  rows; the rank deficit ``sum of own ranks - rank(J)`` is zero for most assemblies
  (no loop, no duplicate), and then nothing is redundant. Where it is not, the prefix
  ranks of the rows (each by the inertia count above) are bisected for the
  constraints that add no rank: a factorization per step, a few per redundant one.
- **Conflicting constraints**: those the state leaves unsatisfied.
"""

import functools
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from energies.rotations import POSE_SIZE

RANK_TOLERANCE = 1e-6  # relative singular value of J below which a direction is free
PART_RANK_TOLERANCE = 1e-6  # singular values of a part's block of the filtered probes
ROTATION_TOLERANCE = 1e-4  # of a freedom's rotation part: a turn about an axis farther
# than 10,000 part sizes away is a translation
PROBES = 10  # random vectors; more than the 6 unknowns of a pose
FILTER_SOLVES = 4


@dataclass(frozen=True)
class Rotation:
    """An instantaneous rotation about ``axis (3,)`` through ``point (3,)`` (world frame)."""

    axis: np.ndarray
    point: np.ndarray


@dataclass
class PartFreedom:
    """Freedoms one part has left: pure translations and rotations, in world axes."""

    part: str
    translations: list = field(default_factory=list)  # unit (3,) directions
    rotations: list = field(default_factory=list)  # Rotation

    @property
    def count(self):
        return len(self.translations) + len(self.rotations)

    def describe(self):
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

    names: list
    translations: np.ndarray
    translation_count: np.ndarray
    axes: np.ndarray
    points: np.ndarray
    rotation_count: np.ndarray

    @property
    def counts(self):
        return self.translation_count + self.rotation_count

    def part(self, k):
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
    redundant: list  # Finding: constraints implied by the ones before them
    conflicting: list  # Finding: constraints the state leaves unsatisfied

    @functools.cached_property
    def parts(self):
        """``PartFreedom`` of every free part, in part order."""
        return [self.freedoms.part(k) for k in range(len(self.freedoms.names))]

    def describe(self):
        lines = [f"{self.dof} degree{'s' * (self.dof != 1)} of freedom left"]
        lines += [f"  {p.describe()}" for p in self.parts if p.count]
        lines += [f"  redundant: {f.label}[{f.instance}]" for f in self.redundant]
        lines += [
            f"  conflicting: {f.label}[{f.instance}] (residual {f.residual:.3g})"
            for f in self.conflicting
        ]
        return "\n".join(lines)


def _vector(v):
    return "(" + ", ".join(f"{x:.3g}" for x in np.where(np.abs(v) < 5e-13, 0.0, v)) + ")"


class NotFactored(RuntimeError):
    """The symmetric factorization was not accurate enough to count its pivots."""


def _symmetric_factor(matrix):
    """SuperLU of a symmetric matrix with diagonal pivots in a fill-reducing order."""
    return spla.splu(
        sp.csc_matrix(matrix),
        permc_spec="MMD_AT_PLUS_A",
        diag_pivot_thresh=0.0,
        options={"SymmetricMode": True},
    )


def nullity(normal, shift):
    """Number of eigenvalues of the symmetric PSD ``normal`` below ``shift``.

    The inertia of ``normal - shift I`` (Sylvester): its negative pivots, where the
    factorization took every pivot on the diagonal and solves accurately; the shift is
    nudged up to twice where it did not.
    """
    n = normal.shape[0]
    if n == 0:
        return 0
    rng = np.random.default_rng(1)
    for nudge in (1.0, 1.13, 1.41, 2.0):
        shifted = (normal - nudge * shift * sp.identity(n)).tocsc()
        try:
            factor = _symmetric_factor(shifted)
        except RuntimeError:
            continue
        if not np.array_equal(factor.perm_r, factor.perm_c):
            continue
        b = rng.normal(size=n)
        x = factor.solve(b)
        scale = abs(shifted).max() * np.abs(x).max() + np.abs(b).max()
        if np.abs(shifted @ x - b).max() <= 1e-8 * scale:
            return int(np.count_nonzero(factor.U.diagonal() < 0))
    raise NotFactored("the rank of the constraint Jacobian could not be counted")


def _scaled_rows(problem, state):
    values, jacobian, owner = problem.rows(state)
    scale = problem.variable_scale()
    return jacobian @ sp.diags(scale), owner, scale


def _shift(normal):
    """``tau``: the squared rank tolerance times a bound on the largest eigenvalue."""
    bound = float(np.asarray(abs(normal).sum(axis=1)).max(initial=0.0))
    return RANK_TOLERANCE**2 * max(1.0, bound)


def _probes(normal, shift, count, rng):
    """``(n, count)`` random vectors filtered towards the null space of ``normal``."""
    n = normal.shape[0]
    mu = shift / 100.0
    factor = _symmetric_factor((normal + mu * sp.identity(n)).tocsc())
    probes = rng.normal(size=(n, count))
    for _ in range(FILTER_SOLVES):
        probes = mu * factor.solve(probes)
    return probes


def _span(vectors, tolerance):
    """Orthonormal bases ``(F, d, d)`` (columns) of the spans of ``vectors (F, d, k)`` and
    their ranks ``(F,)``; columns beyond the rank are zero."""
    u, s, _ = np.linalg.svd(vectors, full_matrices=False)
    rank = np.sum(s > tolerance, axis=1)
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
        keep = (length > 1e-6) & (count < rank)
        out[rows[keep], :, count[keep]] = v[keep] / length[keep, None]
        count += keep
    return out


def part_freedoms(problem, state, probes, scale):
    """``Freedoms`` of the free parts from null-space probes ``(n, k)`` in scaled unknowns."""
    names = [problem.names[i] for i in problem.free_parts]
    count = len(names)
    blocks = probes[: problem.pose_size].reshape(count, POSE_SIZE, -1)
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


def _own_ranks(jacobian, owner, count, shift):
    """Rank ``(K,)`` of each instance's own rows (singular values above ``sqrt(shift)``)."""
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
        ranks[chosen] = np.sum(np.linalg.eigvalsh(blocks) > shift, axis=1)
    return ranks


def redundant_instances(jacobian, owner, count, shift, nullity_of_all=None):
    """Instances whose rows lie in the span of the rows of the instances before them.

    Rows are in instance order; ``nullity_of_all``, where known, is that of the whole
    ``J^T J`` at ``shift``. Returns the indices, ascending.
    """
    if count == 0:
        return []
    own = _own_ranks(jacobian, owner, count, shift)
    total = np.concatenate([[0], np.cumsum(own)])
    ends = np.searchsorted(owner, np.arange(count + 1))  # rows of instances < k: [0, ends[k])
    n = jacobian.shape[1]

    @functools.cache
    def deficit(k):
        if k == count and nullity_of_all is not None:
            return int(total[k] - (n - nullity_of_all))
        rows = jacobian[: ends[k]]
        return int(total[k] - (n - nullity((rows.T @ rows).tocsc(), shift)))

    found = []

    def search(low, high):
        added = deficit(high) - deficit(low)
        if added == 0:
            return
        if added == total[high] - total[low]:  # no instance in between adds any rank
            found.extend(k for k in range(low, high) if own[k] > 0)
            return
        if high == low + 1:
            if own[low] > 0 and deficit(high) - deficit(low) == own[low]:
                found.append(low)
            return
        middle = (low + high) // 2
        search(low, middle)
        search(middle, high)

    search(0, count)
    return found


def diagnose(problem, state, tolerance=1e-10, rng=None):
    """Freedoms, redundant and conflicting constraints of a problem at a state.

    ``tolerance`` is the energy below which a constraint counts as satisfied.
    """
    jacobian, owner, scale = _scaled_rows(problem, state)
    normal = (jacobian.T @ jacobian).tocsc()
    shift = _shift(normal)
    dof = nullity(normal, shift)
    probes = _probes(normal, shift, PROBES, rng or np.random.default_rng(0))
    which, instance = problem.instances()
    labels = [b.label for b in problem.bindings]
    redundant = [
        Finding(labels[which[i]], int(which[i]), int(instance[i]))
        for i in redundant_instances(jacobian.tocsr(), owner, len(which), shift, dof)
    ]
    per_binding = problem.instance_residuals(state)
    offsets = np.cumsum([0] + [r.size for r in per_binding])[:-1]
    flat = np.concatenate(per_binding or [np.zeros(0)])
    residuals = flat[offsets[which] + instance] if which.size else flat
    limit = max(np.sqrt(tolerance), 1e-9)
    worst = np.flatnonzero(residuals > limit)
    worst = worst[np.argsort(-residuals[worst], kind="stable")]
    conflicting = [
        Finding(labels[which[i]], int(which[i]), int(instance[i]), float(residuals[i]))
        for i in worst
    ]
    return Diagnosis(dof, part_freedoms(problem, state, probes, scale), redundant, conflicting)
