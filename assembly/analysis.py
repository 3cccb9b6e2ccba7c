"""Diagnostics at a solution: freedoms left per part, redundant and conflicting constraints.

All of it comes from the singular value decomposition of the stacked, unweighted
constraint Jacobian (soft and hard rows, inequalities where violated), its translation
columns scaled by the size of their part so that lengths and angles weigh alike: its
null space gives the freedoms, and the rank each constraint adds to those before it tells which
constraints are implied by others. The analysis is dense; it is meant for assemblies
of up to a few hundred parts.
"""

from dataclasses import dataclass, field

import numpy as np

from energies.rotations import POSE_SIZE

RANK_TOLERANCE = 1e-8
PART_RANK_TOLERANCE = 1e-6  # on blocks of an orthonormal basis: below is roundoff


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
    """A constraint named by the label of its term and its instance index."""

    label: str
    binding: int
    instance: int
    residual: float = 0.0


@dataclass
class Diagnosis:
    dof: int  # freedoms of all unknowns, sliding surface parameters included
    parts: list  # PartFreedom of every free part
    redundant: list  # Finding: constraints implied by the ones before them
    conflicting: list  # Finding: constraints the solution leaves unsatisfied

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


def null_space(matrix, tolerance=RANK_TOLERANCE):
    """Orthonormal basis ``(n, d)`` of the null space of a dense matrix."""
    n = matrix.shape[1]
    if matrix.shape[0] == 0:
        return np.eye(n)
    _, singular, vt = np.linalg.svd(matrix, full_matrices=True)
    rank = int(np.sum(singular > tolerance * max(1.0, singular.max(initial=0.0))))
    return vt[rank:].T


def part_freedoms(problem, state, basis, scale):
    """``PartFreedom`` of each free part from an orthonormal null-space basis.

    The basis is in scaled unknowns (``unknown / scale``), where a part's translation
    counts in units of its size, so that ranks compare like with like.
    """
    out = []
    for k, part_index in enumerate(problem.free_parts):
        rows = slice(POSE_SIZE * k, POSE_SIZE * (k + 1))
        block = basis[rows]
        size = scale[rows][0]
        translation, rotation = block[:3], block[3:]
        freedom = PartFreedom(problem.parts[part_index].name)
        _, s, vt = np.linalg.svd(rotation, full_matrices=True)
        rank = int(np.sum(s > PART_RANK_TOLERANCE))
        rotation_free = vt[rank:].T
        if rotation_free.size:
            tu, ts, _ = np.linalg.svd(translation @ rotation_free, full_matrices=False)
            count = int(np.sum(ts > PART_RANK_TOLERANCE))
            freedom.translations = [tu[:, j] for j in range(count)]
        sliding = np.array(freedom.translations).reshape(-1, 3)
        origin = state.translations[part_index]
        for j in range(rank):
            coefficients = vt[j] / s[j]
            axis = rotation @ coefficients
            shift = translation @ coefficients
            shift -= sliding.T @ (sliding @ shift)
            shift -= (shift @ axis) * axis
            freedom.rotations.append(Rotation(axis, origin + size * np.cross(axis, shift)))
        out.append(freedom)
    return out


def redundant_instances(jacobian, owner, count, tolerance=RANK_TOLERANCE):
    """Instances whose rows lie in the span of the rows of the instances before them."""
    basis = np.zeros((jacobian.shape[1], 0))
    order = np.argsort(owner, kind="stable")
    starts = np.searchsorted(owner[order], np.arange(count + 1))
    redundant = []
    for instance in range(count):
        rows = jacobian[order[starts[instance] : starts[instance + 1]]]
        scale = np.abs(rows).max(initial=0.0)
        if scale == 0.0:
            continue
        rest = rows.T - basis @ (basis.T @ rows.T)
        u, s, _ = np.linalg.svd(rest, full_matrices=False)
        new = u[:, s > tolerance * max(1.0, scale)]
        if new.shape[1] == 0:
            redundant.append(instance)
        basis = np.hstack([basis, new])
    return redundant


def diagnose(problem, state, tolerance=1e-10):
    """Freedoms, redundant and conflicting constraints of a problem at a state.

    ``tolerance`` is the energy below which a constraint counts as satisfied.
    """
    values, jacobian, owner = problem.rows(state)
    scale = problem.variable_scale()
    dense = jacobian.toarray() * scale
    basis = null_space(dense)
    which, instance = problem.instances()
    labels = [problem.bindings[b].label for b in which]
    found = redundant_instances(dense, owner, len(which))
    redundant = [Finding(labels[i], int(which[i]), int(instance[i])) for i in found]
    per_binding = problem.instance_residuals(state)
    residuals = np.array([per_binding[b][i] for b, i in zip(which, instance, strict=True)])
    limit = max(np.sqrt(tolerance), 1e-9)
    conflicting = [
        Finding(labels[i], int(which[i]), int(instance[i]), residual=float(residuals[i]))
        for i in np.argsort(-residuals, kind="stable")
        if residuals[i] > limit
    ]
    return Diagnosis(
        basis.shape[1], part_freedoms(problem, state, basis, scale), redundant, conflicting
    )
