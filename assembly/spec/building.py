"""Building the problem of a checked spec: constraint records to vectorized terms.

Constraints of one type whose options agree (and that leave out the same optional
keys, and are all soft or all hard) become one term with an instance per constraint,
wherever they stand in the file; a ``samples`` key gives an instance per sample point.
Rows are stacked in file order, so a spec solves as if each constraint were a term of
its own, only faster.
"""

from dataclasses import dataclass

import numpy as np

from assembly.core.errors import InputError
from assembly.core.problem import Problem
from assembly.spec.constraints import WORLD
from assembly.spec.reading import Spec
from energies.registry import ENERGIES

_STACKED = ("point", "vector", "direction", "number", "angle", "count")


@dataclass(frozen=True)
class Placement:
    """Where each constraint of a spec lives in its problem.

    ``binding (C,)`` is the index of its term in ``problem.bindings`` and its instances
    are ``start (C,)`` to ``stop (C,)`` there; ``constraint_of`` maps, per binding, each
    instance to the index of its constraint.
    """

    binding: np.ndarray
    start: np.ndarray
    stop: np.ndarray
    constraint_of: list

    def residuals(self, residuals: list) -> np.ndarray:
        """``(C,)``: the largest instance residual of each constraint (the term's units),
        from ``problem.instance_residuals``: one ``(instances,)`` array per binding."""
        out = np.zeros(len(self.binding))
        for k, values in enumerate(residuals):
            owners = self.constraint_of[k]
            if values.size:
                np.maximum.at(out, owners, values)
        return out

    def errors(self, errors: list) -> tuple[list, list, list]:
        """``(position, angle, offset)``, each ``(C,)`` with ``None`` where a
        constraint's term has no such part: the largest instance error of each
        constraint (length units, radians) and the world offset ``(3,)`` of its worst
        instance, from ``problem.instance_errors``: one ``Errors`` per binding."""
        count = len(self.binding)
        largest = {"position": np.zeros(count), "angle": np.zeros(count)}
        given = {"position": np.zeros(count, bool), "angle": np.zeros(count, bool)}
        offsets: list = [None] * count
        for k, found in enumerate(errors):
            owners = np.asarray(self.constraint_of[k])
            for part in largest:
                values = getattr(found, part)
                if values is not None and values.size:
                    np.maximum.at(largest[part], owners, values)
                    given[part][owners] = True
            if found.offset is not None and found.position is not None and owners.size:
                worst = np.lexsort((found.position, owners))  # by owner, largest last
                last = worst[np.r_[owners[worst][1:] != owners[worst][:-1], True]]
                for instance in last:
                    offsets[int(owners[instance])] = found.offset[instance].tolist()
        position, angle = (
            [float(v) if g else None for v, g in zip(largest[p], given[p], strict=True)]
            for p in ("position", "angle")
        )
        return position, angle, offsets


def _option_key(value):
    return value if isinstance(value, (int, float, str, type(None))) else id(value)


def _groups(constraints):
    """Constraints grouped by type, hardness, options and the optional keys they give."""
    groups = {}
    for constraint in constraints:
        energy = ENERGIES[constraint.type]
        key = (
            constraint.type,
            constraint.hard,
            tuple(_option_key(constraint.values.get(k.name)) for k in energy.keys if k.option),
            tuple(k.name in constraint.values for k in energy.keys),
        )
        groups.setdefault(key, []).append(constraint)
    return list(groups.values())


def _samples(spec):
    """Surface samples of every ``samples`` key, drawn in file order from one generator."""
    rng = np.random.default_rng(0)
    drawn = {}
    for constraint in spec.constraints:
        energy = ENERGIES[constraint.type]
        for key in energy.keys:
            if key.kind == "samples":
                part = constraint.values[key.name]
                count = constraint.values[energy.count_key.name]
                drawn[constraint.index, key.name] = part.mesh.sample(count, seed=rng)
    return drawn


def build_problem(spec: Spec) -> tuple[Problem, Placement]:
    """The ``Problem`` of a spec and the ``Placement`` of its constraints; an
    ``InputError`` where a constraint's start cannot be made."""
    problem = Problem(spec.parts, world_from_part=spec.world_from_part)
    drawn = _samples(spec)
    count = len(spec.constraints)
    binding_of = np.zeros(count, dtype=np.int64)
    start, stop = np.zeros(count, dtype=np.int64), np.zeros(count, dtype=np.int64)
    constraint_of = []
    for group in _groups(spec.constraints):
        energy = ENERGIES[group[0].type]
        sampled = [k.name for k in energy.keys if k.kind == "samples"]
        sizes = np.array(
            [len(drawn[c.index, sampled[0]]) if sampled else 1 for c in group], dtype=np.int64
        )
        columns, options = {}, {}
        for key in energy.keys:
            if key.name not in group[0].values:
                continue
            if key.option:
                options[key.name] = group[0].values[key.name]
            elif key.kind == "samples":
                columns[key.name] = np.concatenate([drawn[c.index, key.name] for c in group])
            elif key.kind in _STACKED:
                columns[key.name] = np.array([c.values[key.name] for c in group])
            else:
                columns[key.name] = [c.values[key.name] for c in group]
        starts = _starts(energy, group, spec)
        for name in starts[0] if starts else ():
            if name != "uv":
                columns[name] = np.array([start[name] for start in starts])
        term = energy.build(columns, options, int(sizes.sum()))
        sides = [np.repeat(_frames(problem, group, side), sizes) for side in term.sides]
        indices = np.array([c.index for c in group], dtype=np.int64)
        uv = [np.array([s["uv"][k] for s in starts]) for k in range(len(term.uv_sides))]
        problem.add(
            term,
            sides,
            weight=np.repeat([c.weight for c in group], sizes),
            hard=group[0].hard,
            uv=uv,
            label=group[0].type,
            order=np.repeat(indices, sizes),
        )
        first = np.cumsum(sizes) - sizes
        binding_of[indices] = len(problem.bindings) - 1
        start[indices], stop[indices] = first, first + sizes
        constraint_of.append(np.repeat(indices, sizes))
    return problem, Placement(binding_of, start, stop, constraint_of)


def _frames(problem, group, side):
    """``(len(group),)`` the frame each constraint of a group binds on ``side``: its
    part's own, the part's end frame, or the world."""
    out = np.empty(len(group), dtype=np.int64)
    for k, c in enumerate(group):
        index = c.sides.get(side, WORLD)
        if index == WORLD:
            out[k] = problem.world
        else:
            out[k] = problem.end_frame[index] if c.ends.get(side) else index
    return out


def _starts(energy, group, spec):
    """The entry's ``start`` of each constraint of a group (see ``EnergyType``), or ``[]``."""
    if energy.start is None:
        return []
    starts = []
    for c in group:
        pose_a, pose_b = (
            np.eye(4) if c.sides.get(s, WORLD) == WORLD else spec.world_from_part[c.sides[s]]
            for s in ("a", "b")
        )
        bounds = (
            np.zeros((2, 3))
            if c.sides.get(s, WORLD) == WORLD
            else np.asarray(spec.parts[c.sides[s]].mesh.bounds, dtype=float)
            for s in ("a", "b")
        )
        try:
            starts.append(energy.start(c.values, np.linalg.inv(pose_a) @ pose_b, *bounds))
        except ValueError as error:
            raise InputError(spec.path, c.where, str(error)) from None
    return starts
