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

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import trimesh

from energies.contacts import FaceOnPlane, SurfaceContact
from energies.implicit import MeshImplicit
from energies.surfaces import Plane
from energies.terms import (
    AxisParallel,
    Distance,
    Mate,
    NoPenetration,
    PointOnSurface,
    PointToFixed,
    PointToPoint,
    Slope,
    Term,
)
from energies.tolerances import MIN_DIRECTION_LENGTH

REQUIRED = object()
FEATURE_KINDS = ("point", "port", "surface", "direction", "samples", "solid")
VALUE_KINDS = ("number", "angle", "vector", "count")


class Invalid(ValueError):
    """Values of one constraint that do not go together; ``key`` is the key to blame."""

    def __init__(self, key: str | None, message: str) -> None:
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
    def required(self) -> bool:
        return self.default is REQUIRED


@dataclass(frozen=True)
class EnergyType:
    """A constraint type of the spec and how its constraints become one term.

    ``term`` is the class of the term, or a tuple of the classes it may be.

    ``build(columns, options, count) -> term`` of ``count`` instances: ``columns`` maps
    every key that is not an option to its values over the instances, stacked
    (``(m, 3)`` points and vectors, ``(m,)`` numbers, a list of ``m`` ports; a
    ``samples`` key the points of all its constraints); ``options`` maps the option
    keys to their one value. Keys left out (default ``None``) are in neither.
    ``check(values)`` sees one constraint: a dict by key whose feature keys hold
    ``(part, value)`` pairs (part an opaque handle, ``None`` for the world) and whose
    other keys hold values; it returns them, rearranged where the term needs it (sides
    swapped, say), or raises ``Invalid``.
    ``start(values, a_from_b, bounds_a, bounds_b)`` sees one constraint at the start
    (``values`` by key, without parts; ``b``'s pose in ``a``'s frame ``(4, 4)``; the
    bounding box ``(2, 3)`` of each side's mesh in its own frame, zeros for the world)
    and returns a dict: under ``"uv"`` the starting surface parameters ``(2,)`` of each
    uv side of the term, under any other name a column that ``build`` finds stacked
    beside the keys'.
    """

    name: str
    term: type | tuple[type, ...]
    keys: tuple[Key, ...]
    build: Callable[[dict[str, Any], dict[str, Any], int], Term]
    check: Callable[[dict[str, Any]], dict[str, Any]] | None = None
    start: Callable[..., dict[str, Any]] | None = None

    @property
    def count_key(self) -> Key | None:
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
    gaps = columns["gap"]
    if "twist" not in columns:
        return Mate(origins_a, axes_a, origins_b, axes_b, gaps=gaps)
    return Mate(origins_a, axes_a, origins_b, axes_b, ups_a, ups_b, columns["twist"], gaps)


def _check_mate(values):
    if values.get("gap", 0.0) < 0:
        raise Invalid("gap", f"expected a root gap of 0 or more (a length), got {values['gap']:g}")
    if values.get("twist") is not None:
        for side in ("a", "b"):
            if values[side][1][2] is None:
                raise Invalid("twist", f"port {side} has no up vector to measure twist by")
    return values


def _check_slope(values):
    if not np.linalg.norm(values["normal"]) > MIN_DIRECTION_LENGTH:
        raise Invalid("normal", "a plane's normal must not have zero length")
    return values


def _check_contact(values):
    if isinstance(values["a"][1], MeshImplicit):
        if isinstance(values["b"][1], MeshImplicit):
            raise Invalid(None, "surface_contact needs a parametric surface on one side at least")
        return {**values, "a": values["b"], "b": values["a"]}
    return values


def _contact_start(values, a_from_b, bounds_a, bounds_b):
    """Where a contact starts: the sliding points, or the face of a mesh seated on a plane.

    A sliding point starts at a's point nearest b's centre, b's at its point nearest
    that. A plane of ``a`` against a mesh ``b`` seats a flat face of the mesh instead:
    the one that most nearly faces the plane, the nearest to the plane's point under
    the smaller part's centre among those that face it alike (``seat_face``:
    ``SEAT_SAMPLES`` samples of it and its normal, in b's frame).
    """
    surface_a, surface_b = values["a"], values["b"]
    b_from_a = np.linalg.inv(a_from_b)
    centre_b = bounds_b.mean(axis=0)
    uv_a = surface_a.project((a_from_b[:3, :3] @ centre_b + a_from_b[:3, 3])[None])[0]
    if isinstance(surface_b, MeshImplicit):
        if not isinstance(surface_a, Plane):
            return {"uv": [uv_a]}
        smaller_a = np.ptp(bounds_a, axis=0).max() < np.ptp(bounds_b, axis=0).max()
        if smaller_a:
            uv_a = surface_a.project(bounds_a.mean(axis=0)[None])[0]
        point_a = surface_a.evaluate(uv_a[None]).point[0]
        point_b = b_from_a[:3, :3] @ point_a + b_from_a[:3, 3]
        facing = -(b_from_a[:3, :3] @ surface_a.axis)
        face, normal = seat_face(surface_b, point_b, facing)
        return {"face": face, "face_normal": normal}
    point_a = surface_a.evaluate(uv_a[None]).point[0]
    point_b = b_from_a[:3, :3] @ point_a + b_from_a[:3, 3]
    return {"uv": [uv_a, surface_b.project(point_b[None])[0]]}


SEAT_SAMPLES = 32
ASIDE = 10.0


@functools.cache
def _flat_faces(implicit):
    """Flat faces of a mesh: ``(label of each triangle (F,), normal of each face (G, 3))``.

    Coplanar neighbouring triangles form one face (trimesh's facets); a triangle in
    none is a face of its own.
    """
    mesh = trimesh.Trimesh(implicit.vertices, implicit.faces, process=False)
    label = np.full(len(mesh.faces), -1, dtype=np.int64)
    for index, facet in enumerate(mesh.facets):
        label[facet] = index
    alone = np.flatnonzero(label < 0)
    label[alone] = len(mesh.facets) + np.arange(alone.size)
    first = np.zeros(label.max() + 1, dtype=np.int64)
    first[label[::-1]] = np.arange(len(label))[::-1]
    return label, implicit.face_normals[first]


def seat_face(
    implicit: MeshImplicit, point: np.ndarray, facing: np.ndarray, samples: int = SEAT_SAMPLES
) -> tuple[np.ndarray, np.ndarray]:
    """``SEAT_SAMPLES`` area-weighted samples ``(K, 3)`` of a mesh's flat face and its normal.

    The face is, among those whose normal is within 60 degrees of ``facing (3,)`` (mesh
    frame), the one of least score: where the line through ``point (3,)`` along
    ``facing`` crosses the plane of each of its triangles, the distance along the line
    plus ``ASIDE`` times the distance from the crossing to the triangle, plus ``1 -
    cos`` of the face's turn from ``facing`` times the mesh's diagonal. That is the face
    most nearly facing the plane, and of those that face it alike the one straight
    across from ``point``. ``ValueError`` where none faces it.
    """
    label, normals = _flat_faces(implicit)
    candidates = np.flatnonzero(normals[label] @ facing > 0.5)
    if candidates.size == 0:
        raise ValueError("the mesh has no flat face that faces the plane")
    triangles = implicit.vertices[implicit.faces[candidates]]
    normal = implicit.face_normals[candidates]
    along = np.einsum("ij,ij->i", triangles[:, 0] - point, normal) / (normal @ facing)
    crossing = point + along[:, None] * facing
    aside = np.linalg.norm(trimesh.triangles.closest_point(triangles, crossing) - crossing, axis=1)
    turned = implicit.scale * (1.0 - normals[label[candidates]] @ facing)
    score = np.abs(along) + ASIDE * aside + turned
    chosen = label[candidates[np.argmin(score)]]
    face = trimesh.Trimesh(implicit.vertices, implicit.faces[label == chosen], process=False)
    drawn, _ = trimesh.sample.sample_surface(face, samples, seed=np.random.default_rng(0))
    return drawn, normals[chosen]


def _build_contact(columns, options, count):
    if "face" in columns:
        return FaceOnPlane(
            options["a"], columns["face"], columns["face_normal"], options["normal_weight"]
        )
    return SurfaceContact(options["a"], options["b"], options["normal_weight"], count=count)


ENERGIES: dict[str, EnergyType] = {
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
                Key("gap", "number", default=0.0),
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
            (SurfaceContact, FaceOnPlane),
            (
                Key("a", "surface", side="a", option=True),
                Key("b", "surface", side="b", option=True),
                Key("normal_weight", "number", default=1.0, option=True),
            ),
            _build_contact,
            check=_check_contact,
            start=_contact_start,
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
            "slope",
            Slope,
            (
                Key("a", "direction", side="a"),
                Key("value", "number"),
                Key("normal", "vector", default=(0.0, 0.0, 1.0)),
            ),
            lambda c, o, m: Slope(c["a"], c["value"] / 100.0, c["normal"]),
            check=_check_slope,
        ),
        EnergyType(
            "distance",
            Distance,
            (Key("a", "point", side="a"), Key("b", "point", side="b"), Key("value", "number")),
            lambda c, o, m: Distance(c["a"], c["b"], c["value"]),
        ),
    )
}
