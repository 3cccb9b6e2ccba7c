"""The registry of constraint types: what a spec file may say, and the term it becomes.

``ENERGIES`` maps each spec ``type`` to an ``EnergyType``: its term class, its keys
and its builder. The spec loader of ``assembly`` reads and checks a constraint by its
keys and resolves each to a value of its kind; constraints of one type whose options
agree are then built into one term with many instances. A new energy is one term and
one entry here.

Kinds of keys and the values they resolve to (part coordinates of the named part):

- ``point``: a point or a port of a part, ``"part.name"`` -> its origin ``(3,)``
- ``port``: a port, ``"part.name"`` -> ``(origin (3,), axis (3,), up (3,) or None)``
- ``surface``: a surface, ``"part.name"`` (``"part.mesh"`` for the mesh) -> a surface
  of ``energies.surfaces`` or an ``energies.implicit.MeshImplicit``
- ``direction``: a port's axis, ``"part.name"``, or a world vector ``[x, y, z]`` -> unit ``(3,)``
- ``samples``: a part name -> points ``(k, 3)`` sampled on its mesh surface, ``k`` from
  the type's ``count`` key; each point is one instance of the term
- ``solid``: a part name -> its mesh's ``MeshImplicit``
- ``number``, ``angle`` (degrees in files, radians here), ``vector`` (world ``(3,)``),
  ``count`` (a positive whole number)

Feature kinds (all but the last four) bind the key's ``side`` of the term to the part
they name; a world vector binds it to the world frame. A key marked ``option`` has one
value per term: constraints that differ in it become separate terms. An optional key
whose default is ``None`` may be left out; constraints that give it and those that do
not become separate terms too.
"""

from dataclasses import dataclass
from typing import Callable

import numpy as np

from energies.implicit import MeshImplicit
from energies.terms import (
    AxisParallel,
    Distance,
    Mate,
    NoPenetration,
    PointOnSurface,
    PointToFixed,
    PointToPoint,
    SurfaceContact,
)

REQUIRED = object()
FEATURE_KINDS = ("point", "port", "surface", "direction", "samples", "solid")
VALUE_KINDS = ("number", "angle", "vector", "count")


class Invalid(ValueError):
    """Values of one constraint that do not go together; ``key`` is the key to blame."""

    def __init__(self, key, message):
        super().__init__(message)
        self.key = key


@dataclass(frozen=True)
class Key:
    """One key of a constraint type in a spec file."""

    name: str
    kind: str
    default: object = REQUIRED
    side: str | None = None  # the term side a feature key binds
    option: bool = False  # one value per term

    @property
    def required(self):
        return self.default is REQUIRED


@dataclass(frozen=True)
class EnergyType:
    """A constraint type of the spec and how its constraints become one term.

    ``build(columns, options, count) -> term`` of ``count`` instances: ``columns`` maps
    every key that is not an option to its values over the instances, stacked
    (``(m, 3)`` points and vectors, ``(m,)`` numbers, a list of ``m`` ports; a
    ``samples`` key the points of all its constraints); ``options`` maps the option
    keys to their one value. Keys left out (default ``None``) are in neither.
    ``check(values)`` sees one constraint: a dict by key whose feature keys hold
    ``(part, value)`` pairs (part an opaque handle, ``None`` for the world) and whose
    other keys hold values; it returns them, rearranged where the term needs it (sides
    swapped, say), or raises ``Invalid``.
    ``uv_start(values, a_from_b, centre_b)``, for terms with ``uv_sides``: the starting
    surface parameters ``(2,)`` of each uv side of one constraint (``values`` by key,
    without parts), given ``b``'s pose in ``a``'s frame ``(4, 4)`` and the centre of
    ``b``'s mesh ``(3,)`` in ``b``'s frame.
    """

    name: str
    term: type
    keys: tuple
    build: Callable
    check: Callable | None = None
    uv_start: Callable | None = None

    @property
    def count_key(self):
        """The ``count`` key that sizes a ``samples`` key, or None."""
        return next((k for k in self.keys if k.kind == "count"), None)


def _ports(ports):
    """Stacked ``(origins, axes, ups)`` of ports; ``ups`` is None where any port lacks one."""
    origins = np.array([p[0] for p in ports], dtype=float).reshape(-1, 3)
    axes = np.array([p[1] for p in ports], dtype=float).reshape(-1, 3)
    ups = None if any(p[2] is None for p in ports) else np.array([p[2] for p in ports])
    return origins, axes, ups


def _build_mate(columns, options, count):
    origins_a, axes_a, ups_a = _ports(columns["a"])
    origins_b, axes_b, ups_b = _ports(columns["b"])
    if "twist" not in columns:
        return Mate(origins_a, axes_a, origins_b, axes_b)
    return Mate(origins_a, axes_a, origins_b, axes_b, ups_a, ups_b, columns["twist"])


def _check_mate(values):
    if values.get("twist") is not None:
        for side in ("a", "b"):
            if values[side][1][2] is None:
                raise Invalid("twist", f"port {side} has no up vector to measure twist by")
    return values


def _check_contact(values):
    if isinstance(values["a"][1], MeshImplicit):
        if isinstance(values["b"][1], MeshImplicit):
            raise Invalid(None, "surface_contact needs a parametric surface on one side at least")
        return {**values, "a": values["b"], "b": values["a"]}
    return values


def _contact_uv(values, a_from_b, centre_b):
    """Each surface's point nearest the other part: a's nearest b's centre, b's nearest that."""
    surface_a, surface_b = values["a"], values["b"]
    uv_a = surface_a.project((a_from_b[:3, :3] @ centre_b + a_from_b[:3, 3])[None])[0]
    if isinstance(surface_b, MeshImplicit):
        return [uv_a]
    point_a = surface_a.evaluate(uv_a[None]).point[0]
    b_from_a = np.linalg.inv(a_from_b)
    return [uv_a, surface_b.project((b_from_a[:3, :3] @ point_a + b_from_a[:3, 3])[None])[0]]


def _build_contact(columns, options, count):
    return SurfaceContact(options["a"], options["b"], options["normal_weight"], count=count)


ENERGIES = {
    entry.name: entry
    for entry in (
        EnergyType(
            "point_to_fixed",
            PointToFixed,
            (Key("point", "point", side="a"), Key("target", "vector")),
            lambda c, o, m: PointToFixed(c["point"], c["target"]),
        ),
        EnergyType(
            "point_to_point",
            PointToPoint,
            (Key("a", "point", side="a"), Key("b", "point", side="b")),
            lambda c, o, m: PointToPoint(c["a"], c["b"]),
        ),
        EnergyType(
            "mate",
            Mate,
            (
                Key("a", "port", side="a"),
                Key("b", "port", side="b"),
                Key("twist", "angle", default=None),
            ),
            _build_mate,
            check=_check_mate,
        ),
        EnergyType(
            "point_on_surface",
            PointOnSurface,
            (Key("point", "point", side="a"), Key("surface", "surface", side="b", option=True)),
            lambda c, o, m: PointOnSurface(c["point"], o["surface"].implicit),
        ),
        EnergyType(
            "surface_contact",
            SurfaceContact,
            (
                Key("a", "surface", side="a", option=True),
                Key("b", "surface", side="b", option=True),
                Key("normal_weight", "number", default=1.0, option=True),
            ),
            _build_contact,
            check=_check_contact,
            uv_start=_contact_uv,
        ),
        EnergyType(
            "fit",
            PointOnSurface,
            (
                Key("part", "samples", side="a"),
                Key("target", "surface", side="b", option=True),
                Key("samples", "count", default=2000),
            ),
            lambda c, o, m: PointOnSurface(c["part"], o["target"].implicit),
        ),
        EnergyType(
            "no_penetration",
            NoPenetration,
            (
                Key("a", "samples", side="a"),
                Key("b", "solid", side="b", option=True),
                Key("samples", "count", default=2000),
                Key("margin", "number", default=0.0, option=True),
            ),
            lambda c, o, m: NoPenetration(c["a"], o["b"].implicit, o["margin"]),
        ),
        EnergyType(
            "axis_parallel",
            AxisParallel,
            (Key("a", "direction", side="a"), Key("b", "direction", side="b")),
            lambda c, o, m: AxisParallel(c["a"], c["b"]),
        ),
        EnergyType(
            "distance",
            Distance,
            (Key("a", "point", side="a"), Key("b", "point", side="b"), Key("value", "number")),
            lambda c, o, m: Distance(c["a"], c["b"], c["value"]),
        ),
    )
}
