"""The global least-squares problem: variable blocks, stacked residuals, sparse Jacobian.

Unknowns are one pose block (6 numbers, ``energies.rotations`` convention) per free
part, then one ``(u, v)`` block (2 numbers) per sliding surface parameter. Fixed parts
and the world frame have no columns. Soft terms give the weighted residual
``r = sqrt(w) c`` (``sqrt(w) min(0, c)`` for inequalities) with energy ``E = |r|^2``
and gradient ``2 J^T r``; hard terms are kept apart as constraints ``c = 0`` or
``c >= 0`` for the methods that enforce them exactly.
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from energies.rotations import POSE_SIZE, left_jacobian, orthonormalize, pose_from_matrix, retract

UV_SIZE = 2


@dataclass(frozen=True)
class State:
    """Poses and surface parameters of one configuration.

    ``rotations (P + 1, 3, 3)`` and ``translations (P + 1, 3)`` hold every part's
    ``world_from_part`` in part order, then the world frame (identity) last;
    ``uv (U, 2)`` holds the sliding surface parameters.
    """

    rotations: np.ndarray
    translations: np.ndarray
    uv: np.ndarray


@dataclass(frozen=True)
class Constraints:
    """Hard constraints at a state: ``equality = 0`` and ``inequality >= 0``, with Jacobians."""

    equality: np.ndarray  # (n_eq,)
    equality_jacobian: sp.csr_matrix  # (n_eq, n)
    inequality: np.ndarray  # (n_ineq,)
    inequality_jacobian: sp.csr_matrix  # (n_ineq, n)

    @classmethod
    def none(cls, size):
        """No constraints on ``size`` unknowns."""
        empty = sp.csr_matrix((0, size))
        return cls(np.zeros(0), empty, np.zeros(0), empty)


@dataclass
class Binding:
    """One term added to the problem: which parts and parameters its instances read."""

    term: object
    sides: list  # per side: an int (the same part for every instance) or an (m,) int array
    uv_blocks: list  # per uv side: (m,) indices into State.uv
    sqrt_weight: np.ndarray  # (m, 1)
    hard: bool
    label: str
    order: np.ndarray  # (m,) keys by which rows are stacked


class Problem:
    """A set of parts, the terms that bind them, and the unknowns they leave.

    Parameters
    ----------
    parts : sequence of ``assembly.part.Part``.
    world_from_part : (P, 4, 4) float, the start pose of every part in order; by
        default each part's own ``world_from_part``. Checked as rigid transforms here,
        all at once.
    """

    def __init__(self, parts, world_from_part=None):
        self.parts = list(parts)
        self.names = [part.name for part in self.parts]
        self.index = {name: i for i, name in enumerate(self.names)}
        if len(self.index) != len(self.parts):
            raise ValueError("part names must be unique")
        self.world = len(self.parts)
        self.fixed = np.array([part.fixed for part in self.parts], dtype=bool)
        self.free_parts = np.flatnonzero(~self.fixed)
        self.pose_column = np.full(len(self.parts) + 1, -1, dtype=np.int64)
        self.pose_column[self.free_parts] = POSE_SIZE * np.arange(len(self.free_parts))
        if world_from_part is None:
            world_from_part = [part.world_from_part for part in self.parts]
        start = np.asarray(world_from_part, dtype=float).reshape(-1, 4, 4)
        self._start_rotations, self._start_translations = poses_from_matrices(start)
        size_of = {}  # parts that share a mesh share its size
        for part in self.parts:
            size_of.setdefault(id(part.mesh), part)
        sizes = {key: part.size for key, part in size_of.items()}
        self.sizes = np.array([sizes[id(part.mesh)] for part in self.parts], dtype=float)
        self.bindings = []
        self._uv_start = []
        self._layouts = {}

    @property
    def pose_size(self):
        return POSE_SIZE * len(self.free_parts)

    @property
    def size(self):
        """Number of unknowns."""
        return self.pose_size + UV_SIZE * len(self._uv_start)

    def add(self, term, parts, weight=1.0, hard=False, uv=(), label=None, order=None):
        """Bind a term to parts.

        Parameters
        ----------
        term : a term of ``energies.terms`` with ``count`` instances.
        parts : one entry per side of the term: a part name (every instance), ``None``
            (the world frame), a sequence of ``count`` names, or a ``(count,)`` int array
            of part indices (``problem.world`` for the world frame).
        weight : float or (count,) floats, the energy weight of each instance.
        hard : enforce exactly (methods that take hard constraints) instead of weighting.
        uv : one ``(count, 2)`` array of starting surface parameters per uv side.
        label : the name of the term in diagnostics.
        order : float or (count,) floats: the rows of all terms are stacked by this key
            (ties in the order the instances were added); by default after every
            instance added before.
        """
        if len(parts) != len(term.sides):
            raise ValueError(f"the term has sides {term.sides}, got {len(parts)} parts")
        sides = [self._side(entry, term.count) for entry in parts]
        uv_blocks = []
        for side_index in range(len(term.uv_sides)):
            start = np.asarray(uv[side_index], dtype=float).reshape(term.count, UV_SIZE)
            first = len(self._uv_start)
            self._uv_start.extend(start)
            uv_blocks.append(np.arange(first, first + term.count))
        weight = np.broadcast_to(np.asarray(weight, dtype=float), (term.count,))
        if np.any(weight < 0) or not np.all(np.isfinite(weight)):
            raise ValueError("weights must be finite and non-negative")
        if order is None:
            order = len(self.bindings)
        binding = Binding(
            term,
            sides,
            uv_blocks,
            np.sqrt(weight)[:, None],
            bool(hard),
            label or type(term).__name__,
            np.broadcast_to(np.asarray(order, dtype=float), (term.count,)),
        )
        self.bindings.append(binding)
        self._layouts.clear()
        return binding

    def _side(self, entry, count):
        if entry is None:
            return self.world
        if isinstance(entry, str):
            return self.index[entry]
        if isinstance(entry, np.ndarray) and entry.dtype.kind in "iu":
            indices = entry.astype(np.int64)
        else:
            indices = np.array([self.world if e is None else self.index[e] for e in entry])
        if indices.shape != (count,):
            raise ValueError(f"expected {count} parts, got {len(indices)}")
        if np.any((indices < 0) | (indices > self.world)):
            raise ValueError("part indices out of range")
        return int(indices[0]) if np.all(indices == indices[0]) else indices

    # states

    def initial_state(self):
        rotations = np.concatenate([self._start_rotations, np.eye(3)[None]])
        translations = np.concatenate([self._start_translations, np.zeros((1, 3))])
        uv = np.array(self._uv_start, dtype=float).reshape(-1, UV_SIZE)
        return State(rotations, translations, uv)

    def retract(self, state, delta):
        """The state moved by an increment ``delta (n,)``: poses by the retraction, uv added."""
        delta = np.asarray(delta, dtype=float)
        poses = delta[: self.pose_size].reshape(-1, POSE_SIZE)
        rotations = state.rotations.copy()
        translations = state.translations.copy()
        rotations[self.free_parts], translations[self.free_parts] = retract(
            state.rotations[self.free_parts], state.translations[self.free_parts], poses
        )
        uv = state.uv + delta[self.pose_size :].reshape(-1, UV_SIZE)
        return State(rotations, translations, uv)

    def retraction_jacobian(self, delta):
        """``(n, n)`` CSR: world increments at ``retract(s, delta)`` per unit change of ``delta``.

        ``retract(s, delta)`` is a chart around ``s``; methods that run in the chart
        (nlopt) turn gradients into it by multiplying with the transpose of this matrix.
        Translations and uv map one to one, rotations by the left Jacobian of Exp.
        """
        delta = np.asarray(delta, dtype=float)
        poses = delta[: self.pose_size].reshape(-1, POSE_SIZE)
        blocks = np.zeros((len(poses), POSE_SIZE, POSE_SIZE))
        blocks[:, :3, :3] = np.eye(3)
        blocks[:, 3:, 3:] = left_jacobian(poses[:, 3:])
        first = POSE_SIZE * np.arange(len(poses))[:, None, None]
        rows = np.broadcast_to(first + np.arange(POSE_SIZE)[:, None], blocks.shape).ravel()
        cols = np.broadcast_to(first + np.arange(POSE_SIZE)[None, :], blocks.shape).ravel()
        uv = np.arange(self.pose_size, self.size)
        return sp.csr_matrix(
            (
                np.concatenate([blocks.ravel(), np.ones(uv.size)]),
                (np.concatenate([rows, uv]), np.concatenate([cols, uv])),
            ),
            shape=(self.size, self.size),
        )

    @property
    def has_hard(self):
        return any(b.hard for b in self.bindings)

    def world_from_part(self, state):
        """``(P, 4, 4)``: ``world_from_part`` of every part in order, fixed ones too."""
        out = np.zeros((len(self.parts), 4, 4))
        out[:, :3, :3] = state.rotations[: self.world]
        out[:, :3, 3] = state.translations[: self.world]
        out[:, 3, 3] = 1.0
        return out

    def poses(self, state):
        """``{part name: world_from_part (4, 4)}`` of every part, fixed ones too."""
        return dict(zip(self.names, self.world_from_part(state), strict=True))

    def variable_scale(self):
        """Typical size of each unknown: the part's size for translations, 1 for the rest."""
        scale = np.ones(self.size)
        scale[: self.pose_size].reshape(-1, POSE_SIZE)[:, :3] = self.sizes[self.free_parts, None]
        return scale

    def block_sizes(self):
        """Sizes of the unknowns' blocks in column order: 6 per free part, 2 per uv pair."""
        return np.concatenate(
            [np.full(len(self.free_parts), POSE_SIZE), np.full(len(self._uv_start), UV_SIZE)]
        ).astype(np.int64)

    def column_names(self):
        """A readable name per unknown, e.g. ``elbow.tx`` or ``uv3.u``."""
        names = []
        for i in self.free_parts:
            names += [f"{self.names[i]}.{c}" for c in ("tx", "ty", "tz", "rx", "ry", "rz")]
        for k in range(len(self._uv_start)):
            names += [f"uv{k}.u", f"uv{k}.v"]
        return names

    # evaluation

    def _arguments(self, binding, state):
        poses = [(state.rotations[s], state.translations[s]) for s in binding.sides]
        return poses, [state.uv[block] for block in binding.uv_blocks]

    def _layout(self, bindings):
        """Row starts ``(m,)`` of each binding's instances, stacked by their ``order``, and
        the row count; also the binding index and instance of each stacked instance."""
        key = tuple(id(b) for b in bindings)
        if key not in self._layouts:
            counts = np.array([b.term.count for b in bindings], dtype=np.int64)
            sizes = np.repeat([b.term.size for b in bindings], counts).astype(np.int64)
            order = np.concatenate([b.order for b in bindings] or [np.zeros(0)])
            ranked = np.argsort(order, kind="stable")
            starts = np.empty(order.size, dtype=np.int64)
            starts[ranked] = np.cumsum(sizes[ranked]) - sizes[ranked]
            split = np.cumsum(counts)[:-1]
            which = np.repeat(np.arange(len(bindings)), counts)[ranked]
            instance = (np.arange(order.size) - np.repeat(np.cumsum(counts) - counts, counts))[
                ranked
            ]
            per_binding = np.split(starts, split) if bindings else []
            self._layouts[key] = (per_binding, int(sizes.sum()), which, instance)
        return self._layouts[key]

    def _stack(self, bindings, state, clamp, jacobian=True, weighted=True):
        """Stacked values (and their Jacobian) over some bindings, scaled by the square
        roots of their weights where ``weighted``."""
        starts, n_rows, _, _ = self._layout(bindings)
        residual = np.empty(n_rows)
        triplets = []
        for binding, first in zip(bindings, starts, strict=True):
            poses, uv = self._arguments(binding, state)
            if jacobian:
                evaluation = binding.term.evaluate(poses, uv)
                c = evaluation.values
            else:
                c = binding.term.values(poses, uv)
            m, k = c.shape
            scale = np.broadcast_to(binding.sqrt_weight if weighted else 1.0, c.shape)
            if clamp and binding.term.inequality:
                scale = np.where(c < 0, scale, 0.0)
            rows = first[:, None] + np.arange(k)
            residual[rows] = scale * c
            if not jacobian:
                continue
            columns = [self.pose_column[side] for side in binding.sides] + [
                self.pose_size + UV_SIZE * block for block in binding.uv_blocks
            ]
            blocks = list(evaluation.pose_jacobians) + list(evaluation.uv_jacobians)
            for cols, block in zip(columns, blocks, strict=True):
                triplets.append(_triplets(rows, cols, block * scale[:, :, None]))
        if not jacobian:
            return residual
        return residual, _assemble(triplets, n_rows, self.size)

    def soft(self):
        return [b for b in self.bindings if not b.hard]

    def hard(self):
        return [b for b in self.bindings if b.hard]

    def evaluate(self, state):
        """Weighted soft residual ``r (N,)`` and its Jacobian ``J (N, n)`` (CSR)."""
        return self._stack(self.soft(), state, clamp=True)

    def residual(self, state):
        """The weighted soft residual ``r (N,)`` alone, without the Jacobian."""
        return self._stack(self.soft(), state, clamp=True, jacobian=False)

    def jacobian(self, state):
        return self.evaluate(state)[1]

    def energy(self, state):
        r = self.residual(state)
        return float(r @ r)

    def gradient(self, state):
        r, jac = self.evaluate(state)
        return 2.0 * (jac.T @ r)

    def constraints(self, state, jacobian=True):
        """Hard constraints at a state (weights do not apply to them).

        With ``jacobian=False`` only the values, as ``Constraints`` with empty Jacobians.
        """
        parts = {}
        for inequality in (False, True):
            chosen = [b for b in self.hard() if b.term.inequality == inequality]
            stacked = self._stack(chosen, state, clamp=False, jacobian=jacobian, weighted=False)
            parts[inequality] = stacked if jacobian else (stacked, None)
        return Constraints(*parts[False], *parts[True])

    def rows(self, state):
        """Every term's rows, soft and hard, unweighted, for rank analysis.

        Inequality rows count only where violated. Returns ``(values (N,), jacobian
        (N, n) CSR, owner (N,))`` with ``owner`` the index of each row's instance in
        ``instances()``.
        """
        values, jacobian = self._stack(self.bindings, state, clamp=True, weighted=False)
        _, _, which, _ = self._layout(self.bindings)
        sizes = np.array([b.term.size for b in self.bindings], dtype=np.int64)[which]
        owner = np.repeat(np.arange(which.size), sizes)
        return values, jacobian, owner

    def instances(self):
        """``(binding index (K,), instance index (K,))`` of every instance, in row order."""
        _, _, which, instance = self._layout(self.bindings)
        return which, instance

    def instance_residuals(self, state):
        """Per binding, the norm ``|c|`` of each instance (violation for inequalities)."""
        out = []
        for binding in self.bindings:
            c = binding.term.values(*self._arguments(binding, state))
            if binding.term.inequality:
                c = np.minimum(c, 0.0)
            out.append(np.linalg.norm(c, axis=1))
        return out


def poses_from_matrices(world_from_part):
    """``(R (P, 3, 3), t (P, 3))`` of rigid transforms ``(P, 4, 4)``, all checked at once.

    Raises ValueError naming the first that is not rigid.
    """
    m = check_rigid(world_from_part)
    return orthonormalize(m[:, :3, :3]), m[:, :3, 3].copy()


def check_rigid(world_from_part):
    """Transforms ``(P, 4, 4)`` as a float array, checked as ``pose_from_matrix`` checks
    one; raises its ValueError for the first that is not rigid."""
    m = np.asarray(world_from_part, dtype=float).reshape(-1, 4, 4)
    rotation = m[:, :3, :3]
    last = np.array([0.0, 0.0, 0.0, 1.0])
    bottom = ~np.all(np.abs(m[:, 3] - last) <= 1e-9 + 1e-5 * last, axis=1)
    gram = np.abs(rotation @ np.swapaxes(rotation, 1, 2) - np.eye(3)) <= 1e-6 + 1e-5 * np.eye(3)
    bad = bottom | ~np.all(gram, axis=(1, 2)) | ~(np.linalg.det(rotation) >= 0)
    if bad.any():
        first = int(np.argmax(bad))
        pose_from_matrix(m[first])
        raise ValueError(f"transform {first} is not rigid")
    return m


def _triplets(rows, cols, block):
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


def _assemble(triplets, n_rows, n_cols):
    if triplets:
        rows, cols, data = (np.concatenate(parts) for parts in zip(*triplets, strict=True))
    else:
        rows = cols = np.empty(0, np.int64)
        data = np.empty(0)
    return sp.csr_matrix((data, (rows, cols)), shape=(n_rows, n_cols))
