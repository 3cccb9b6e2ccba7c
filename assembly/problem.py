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

from energies.rotations import (
    POSE_SIZE,
    left_jacobian,
    matrix_from_pose,
    pose_from_matrix,
    retract,
)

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


class Problem:
    """A set of parts, the terms that bind them, and the unknowns they leave.

    Parameters
    ----------
    parts : sequence of ``assembly.part.Part``; their ``world_from_part`` is the start.
    """

    def __init__(self, parts):
        self.parts = list(parts)
        self.index = {part.name: i for i, part in enumerate(self.parts)}
        if len(self.index) != len(self.parts):
            raise ValueError("part names must be unique")
        self.world = len(self.parts)
        free = [i for i, part in enumerate(self.parts) if not part.fixed]
        self.free_parts = np.array(free, dtype=np.int64)
        self.pose_column = np.full(len(self.parts) + 1, -1, dtype=np.int64)
        self.pose_column[self.free_parts] = POSE_SIZE * np.arange(len(free))
        self.bindings = []
        self._uv_start = []

    @property
    def pose_size(self):
        return POSE_SIZE * len(self.free_parts)

    @property
    def size(self):
        """Number of unknowns."""
        return self.pose_size + UV_SIZE * len(self._uv_start)

    def add(self, term, parts, weight=1.0, hard=False, uv=(), label=None):
        """Bind a term to parts.

        Parameters
        ----------
        term : a term of ``energies.terms`` with ``count`` instances.
        parts : one entry per side of the term: a part name (every instance), ``None``
            (the world frame), or a sequence of ``count`` names.
        weight : float or (count,) floats, the energy weight of each instance.
        hard : enforce exactly (methods that take hard constraints) instead of weighting.
        uv : one ``(count, 2)`` array of starting surface parameters per uv side.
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
        binding = Binding(
            term,
            sides,
            uv_blocks,
            np.sqrt(weight)[:, None],
            bool(hard),
            label or type(term).__name__,
        )
        self.bindings.append(binding)
        return binding

    def _side(self, entry, count):
        if entry is None:
            return self.world
        if isinstance(entry, str):
            return self.index[entry]
        indices = np.array([self.world if e is None else self.index[e] for e in entry])
        if indices.shape != (count,):
            raise ValueError(f"expected {count} part names, got {len(indices)}")
        return int(indices[0]) if np.all(indices == indices[0]) else indices

    # states

    def initial_state(self):
        rotations = np.empty((len(self.parts) + 1, 3, 3))
        translations = np.zeros((len(self.parts) + 1, 3))
        for i, part in enumerate(self.parts):
            rotations[i], translations[i] = pose_from_matrix(part.world_from_part)
        rotations[-1] = np.eye(3)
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

    def poses(self, state):
        """``{part name: world_from_part (4, 4)}`` of every part, fixed ones too."""
        return {
            part.name: matrix_from_pose(state.rotations[i], state.translations[i])
            for i, part in enumerate(self.parts)
        }

    def variable_scale(self):
        """Typical size of each unknown: the part's size for translations, 1 for the rest."""
        scale = np.ones(self.size)
        sizes = np.array([self.parts[i].size for i in self.free_parts])
        scale[: self.pose_size].reshape(-1, POSE_SIZE)[:, :3] = sizes[:, None]
        return scale

    def column_names(self):
        """A readable name per unknown, e.g. ``elbow.tx`` or ``uv3.u``."""
        names = []
        for i in self.free_parts:
            names += [f"{self.parts[i].name}.{c}" for c in ("tx", "ty", "tz", "rx", "ry", "rz")]
        for k in range(len(self._uv_start)):
            names += [f"uv{k}.u", f"uv{k}.v"]
        return names

    # evaluation

    def _evaluate(self, binding, state):
        poses = [(state.rotations[s], state.translations[s]) for s in binding.sides]
        uv = [state.uv[block] for block in binding.uv_blocks]
        return binding.term.evaluate(poses, uv)

    def _stack(self, bindings, state, clamp):
        """Stacked scaled values and their Jacobian over some bindings."""
        values, triplets, first_row = [], [], 0
        for binding in bindings:
            evaluation = self._evaluate(binding, state)
            c = evaluation.values
            m, k = c.shape
            scale = np.broadcast_to(binding.sqrt_weight, c.shape)
            if clamp and binding.term.inequality:
                scale = np.where(c < 0, scale, 0.0)
            values.append((scale * c).ravel())
            rows = (first_row + np.arange(m * k)).reshape(m, k)
            columns = [self.pose_column[side] for side in binding.sides] + [
                self.pose_size + UV_SIZE * block for block in binding.uv_blocks
            ]
            blocks = list(evaluation.pose_jacobians) + list(evaluation.uv_jacobians)
            for cols, block in zip(columns, blocks, strict=True):
                triplets.append(_triplets(rows, cols, block * scale[:, :, None]))
            first_row += m * k
        return _assemble(values, triplets, first_row, self.size)

    def soft(self):
        return [b for b in self.bindings if not b.hard]

    def hard(self):
        return [b for b in self.bindings if b.hard]

    def evaluate(self, state):
        """Weighted soft residual ``r (N,)`` and its Jacobian ``J (N, n)`` (CSR)."""
        return self._stack(self.soft(), state, clamp=True)

    def residual(self, state):
        return self.evaluate(state)[0]

    def jacobian(self, state):
        return self.evaluate(state)[1]

    def energy(self, state):
        r = self.residual(state)
        return float(r @ r)

    def gradient(self, state):
        r, jac = self.evaluate(state)
        return 2.0 * (jac.T @ r)

    def constraints(self, state):
        """Hard constraints at a state (weights do not apply to them)."""
        parts = {}
        for inequality in (False, True):
            chosen = [b for b in self.hard() if b.term.inequality == inequality]
            unweighted = [
                Binding(b.term, b.sides, b.uv_blocks, np.ones_like(b.sqrt_weight), True, b.label)
                for b in chosen
            ]
            parts[inequality] = self._stack(unweighted, state, clamp=False)
        return Constraints(*parts[False], *parts[True])

    def rows(self, state):
        """Every term's rows, soft and hard, unweighted, for rank analysis.

        Inequality rows count only where violated. Returns ``(values (N,), jacobian
        (N, n) CSR, owner (N,))`` with ``owner`` the index of each row's instance in
        ``instances()``.
        """
        unit = [
            Binding(b.term, b.sides, b.uv_blocks, np.ones_like(b.sqrt_weight), b.hard, b.label)
            for b in self.bindings
        ]
        values, jacobian = self._stack(unit, state, clamp=True)
        owner = np.concatenate(
            [np.repeat(np.arange(b.term.count), b.term.size) for b in self.bindings]
            or [np.zeros(0, np.int64)]
        )
        offsets = np.cumsum([0] + [b.term.count for b in self.bindings])[:-1]
        binding_of_row = np.concatenate(
            [np.full(b.term.count * b.term.size, k) for k, b in enumerate(self.bindings)]
            or [np.zeros(0, np.int64)]
        )
        return values, jacobian, offsets[binding_of_row] + owner if owner.size else owner

    def instances(self):
        """``(binding index, instance index)`` of every constraint instance, in row order."""
        return [(k, i) for k, b in enumerate(self.bindings) for i in range(b.term.count)]

    def instance_residuals(self, state):
        """Per binding, the norm ``|c|`` of each instance (violation for inequalities)."""
        out = []
        for binding in self.bindings:
            c = self._evaluate(binding, state).values
            if binding.term.inequality:
                c = np.minimum(c, 0.0)
            out.append(np.linalg.norm(c, axis=1))
        return out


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


def _assemble(values, triplets, n_rows, n_cols):
    residual = np.concatenate(values) if values else np.zeros(0)
    if triplets:
        rows, cols, data = (np.concatenate(parts) for parts in zip(*triplets, strict=True))
    else:
        rows = cols = np.empty(0, np.int64)
        data = np.empty(0)
    jacobian = sp.csr_matrix((data, (rows, cols)), shape=(n_rows, n_cols))
    return residual, jacobian
