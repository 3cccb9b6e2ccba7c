"""The ``[[constraints]]`` of a spec: each entry checked against its type's keys in
``energies.registry`` and resolved to the parts, features and values it names.

A feature is named ``"part.feature"``: a port, a point (or a port's origin), a surface
(or ``mesh``, the part's implicit function) or a direction (a port's axis, or a vector
in the world frame); ``samples`` and ``solid`` keys name a part. The features of a
part's moving end (a free length or angle) bind that end's frame.
"""

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from assembly.core.limits import MAX_DEGREES, MAX_SAMPLES
from assembly.core.part import Part
from assembly.spec.checker import Checker, show, suggestion
from energies.registry import ENERGIES, Invalid

if TYPE_CHECKING:
    from assembly.spec.reading import Spec

COMMON_KEYS = frozenset({"type", "weight", "hard"})
WORLD = -1  # the part index of the world frame in a record's sides


@dataclass
class Constraint:
    """One ``[[constraints]]`` entry, checked and resolved.

    ``keys`` holds the entry as written (less ``type``, ``weight`` and ``hard``);
    ``values`` each key's resolved value (see ``energies.registry``); ``sides`` the index
    of the part each side of the term binds (``WORLD`` for the world frame), ``ends``
    the sides that bind the end frame of their part (``assembly.core.parameters``), where
    their features are given; ``where``
    names the entry in messages and ``index`` is its place among the spec's constraints.
    """

    type: str
    keys: dict
    where: str
    weight: float = 1.0
    hard: bool = False
    snapped: bool = False
    values: dict = field(default_factory=dict)
    sides: dict = field(default_factory=dict)
    index: int = 0
    ends: dict = field(default_factory=dict)


class End(NamedTuple):
    """A part's end frame as the side of a constraint (``Constraint.ends``)."""

    part: Part


def read_constraint(check: Checker, spec: "Spec", entry: dict, where: str) -> Constraint:
    """The ``Constraint`` of one entry (a ``[[constraints]]`` table, or one made in
    code) of a spec whose parts are read, at the key path ``where``; ``InputError``
    where it is bad. Its ``index`` is left to the caller."""
    check.table(entry, where)
    kind = entry.get("type")
    if kind is None:
        check.fail(where, 'a constraint needs type = "..."')
    energy = ENERGIES.get(kind) if isinstance(kind, str) else None
    if energy is None:
        check.fail(
            f"{where}.type",
            f"unknown constraint type {show(kind)}{suggestion(kind, ENERGIES)} "
            f"(known: {', '.join(ENERGIES)})",
        )
    names = {key.name for key in energy.keys}
    check.keys(entry, names | COMMON_KEYS, where)
    missing = sorted(key.name for key in energy.keys if key.required and key.name not in entry)
    if missing:
        check.fail(where, f"{kind} needs {', '.join(missing)}")
    weight = check.number(entry.get("weight", 1.0), f"{where}.weight")
    if weight < 0:
        check.fail(f"{where}.weight", "a weight must not be negative")
    hard = check.boolean(entry.get("hard", False), f"{where}.hard")
    raw = {k: v for k, v in entry.items() if k not in COMMON_KEYS}
    values = {}
    for key in energy.keys:
        if key.name in raw:
            values[key.name] = _resolve(check, spec, key, raw[key.name], f"{where}.{key.name}")
        elif key.default is not None:
            values[key.name] = key.default
    try:
        values = energy.check(values) if energy.check else values
    except Invalid as error:
        check.fail(f"{where}.{error.key}" if error.key else where, _named(str(error), raw))
    sides, ends = {}, {}
    for key in energy.keys:
        if key.side is not None and key.name in values:
            part, values[key.name] = values[key.name]
            if isinstance(part, End):
                part, ends[key.side] = part.part, True
            sides[key.side] = WORLD if part is None else spec.index[part.name]
    parts = [s for s in sides.values() if s != WORLD]
    if len(parts) == 2 and parts[0] == parts[1]:
        check.fail(where, f"both sides are on part {spec.parts[parts[0]].name!r}")
    return Constraint(kind, raw, where, float(weight), hard, values=values, sides=sides, ends=ends)


def _named(message, raw):
    """A message about side ``a`` or ``b`` with the reference the entry gives there."""
    for side in ("a", "b"):
        if f"port {side} " in message and isinstance(raw.get(side), str):
            return message.replace(f"port {side} ", f"port {raw[side]!r} ")
    return message


def _not_scan(check, spec, name, where):
    """An ``InputError`` where ``name`` is a scan part: only a fit into it names it."""
    if isinstance(name, str) and name in spec.scans:
        check.fail(
            where,
            f"part {name!r} is a scan: it is fixed, and only a fit names it, as its target "
            f'(target = "{name}.points")',
        )


def _split(check, spec, reference, where):
    if not isinstance(reference, str) or "." not in reference:
        check.fail(where, f'expected "part.feature", got {show(reference)}')
    part_name, feature = reference.split(".", 1)
    _not_scan(check, spec, part_name, where)
    index = spec.index.get(part_name)
    if index is None:
        names = list(spec.index)
        check.fail(
            where,
            f"unknown part {part_name!r}{suggestion(part_name, names)} (parts: {', '.join(names)})",
        )
    return spec.parts[index], feature


def _missing(check, part, name, kinds, where):
    tables = {
        "port": set(part.ports),
        "point": set(part.points) | set(part.ports),
        "surface": set(part.surfaces) | {"mesh"},
    }
    known = sorted(set().union(*(tables[k] for k in kinds)))
    what = " or ".join(kinds)
    check.fail(
        where,
        f"part {part.name!r} has no {what} {name!r}{suggestion(name, known)} "
        f"({what}s: {', '.join(known) or 'none'})",
    )


def _part_reference(check, spec, reference, where):
    _not_scan(check, spec, reference, where)
    index = spec.index.get(reference) if isinstance(reference, str) else None
    if index is None:
        names = list(spec.index)
        check.fail(
            where,
            f"unknown part {show(reference)}{suggestion(reference, names)} "
            f"(parts: {', '.join(names)})",
        )
    return spec.parts[index]


def _rigid(check, part, where):
    if part.shape is not None:
        check.fail(
            where,
            f"part {part.name!r} has a free {part.shape.names[0]}: its mesh is made from the "
            "solved value and cannot carry a constraint; use its ports",
        )


def _resolve(check, spec, key, value, where):
    """The value of one key by its kind; feature kinds give ``(part, value)``."""
    kind = key.kind
    if kind == "number":
        return float(check.number(value, where))
    if kind == "angle":
        return math.radians(check.number(value, where, limit=MAX_DEGREES))
    if kind == "count":
        return int(check.number(value, where, positive=True, integer=True, limit=MAX_SAMPLES))
    if kind == "vector":
        return check.vector(value, where)
    if kind in ("samples", "solid"):
        part = _part_reference(check, spec, value, where)
        _rigid(check, part, where)
        return part, (part.implicit if kind == "solid" else part)
    if kind == "direction" and isinstance(value, list):
        direction = check.vector(value, where, nonzero=True)
        return None, direction / np.linalg.norm(direction)
    part, name = _split(check, spec, value, where)
    if part.shape is not None and name in part.shape.ends and kind != "surface":
        port = part.shape.ends[name]
        return End(part), {"point": port.origin, "direction": port.axis}.get(kind, port)
    if kind == "surface" and name == "mesh":
        _rigid(check, part, where)
    if kind == "point":
        found = part.points.get(name)
        if found is None and name in part.ports:
            found = part.ports[name].origin
    elif kind == "surface":
        found = part.surfaces.get(name)
        if found is None and name == "mesh":
            found = part.implicit
    else:
        found = part.ports.get(name)
        if kind == "direction" and found is not None:
            found = found.axis
    if found is None:
        kinds = {"point": ["point"], "surface": ["surface"]}.get(kind, ["port"])
        _missing(check, part, name, kinds, where)
    return part, found
