"""Reading and checking a spec file: TOML to parts and typed, resolved constraint records.

Every problem with a file is a ``InputError`` naming the file, the place in it and what
is wrong, raised before anything is built, solved or written. A mesh file named by
many parts is read and checked once, with its feature sidecar
``<mesh stem>.features.toml``; its parts share the mesh. The spec's own feature tables
override the sidecar's. ``ports = "auto"`` (in either) finds the pipe ends of the mesh.
Start poses are gathered into one ``(P, 4, 4)`` array and checked all at once.
"""

import itertools
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from assembly.core.errors import shown_path
from assembly.core.limits import MAX_DEGREES, MAX_ITERATIONS, MAX_MAGNITUDE, file_problem
from assembly.core.parameters import Parameter
from assembly.core.part import Part, Port, load_mesh
from assembly.core.poses import check_rigid
from assembly.piping.generated import make, shape_of
from assembly.piping.ports import find_ports
from assembly.spec.checker import Checker, read_toml, show, suggestion
from assembly.spec.kinds import check_kind
from energies.registry import ENERGIES, Invalid
from energies.rotations import exp
from energies.surfaces import SURFACES, scaled

NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_-]*\Z")
COMMON_KEYS = frozenset({"type", "weight", "hard"})
SOLVER_KEYS = frozenset(
    {"method", "tolerance", "max_iterations", "max_seconds", "snap", "snap_twist"}
)
GENERATED_KEYS = ("kind", "size", "schedule", "length", "radius", "angle", "field_fit")
PART_KEYS = frozenset(
    {
        "mesh",
        "fixed",
        "position",
        "rotation",
        "transform",
        "ports",
        "points",
        "surfaces",
        "scale",
        "units",
        *GENERATED_KEYS,
    }
)
UNITS = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4, "ft": 304.8}  # in millimetres
SURFACE_KEYS = {
    "plane": {"point", "normal"},
    "cylinder": {"point", "axis", "radius"},
    "sphere": {"center", "radius"},
    "torus": {"center", "axis", "major_radius", "minor_radius"},
    "cone": {"apex", "axis", "half_angle"},
}
WORLD = -1  # the part index of the world frame in a record's sides
# name: default min, default max, and the open range they must lie in (mm, degrees)
FREE_DEFAULTS = {"length": (1.0, 12000.0, 0.0, math.inf), "angle": (1.0, 179.0, 0.0, 180.0)}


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


@dataclass
class Spec:
    """A checked spec: parts (sharing the meshes of shared files), their start poses
    ``world_from_part (P, 4, 4)`` and the constraints in file order."""

    path: Path
    name: str
    solver: dict
    parts: list
    world_from_part: np.ndarray
    constraints: list = field(default_factory=list)

    def __post_init__(self):
        self.index = {part.name: i for i, part in enumerate(self.parts)}

    def part(self, name):
        return self.parts[self.index[name]]

    def add(self, entry, where, snapped=False):
        """Check, resolve and append a constraint made in code (a snapped mate, say)."""
        constraint = _constraint(Checker(self.path), self, entry, where)
        constraint.snapped = snapped
        constraint.index = len(self.constraints)
        self.constraints.append(constraint)
        return constraint


def _surface(check, value, where):
    check.table(value, where)
    if len(value) != 1:
        check.fail(where, f"a surface is one of {', '.join(SURFACES)}, e.g. {{ plane = {{...}} }}")
    ((kind, params),) = value.items()
    if kind not in SURFACES:
        check.fail(f"{where}.{kind}", f"unknown surface {kind!r}{suggestion(kind, SURFACES)}")
    check.table(params, f"{where}.{kind}")
    check.keys(params, SURFACE_KEYS[kind], f"{where}.{kind}")
    missing = SURFACE_KEYS[kind] - set(params)
    if missing:
        check.fail(f"{where}.{kind}", f"missing {', '.join(sorted(missing))}")
    p = {}
    for key, v in params.items():
        w = f"{where}.{kind}.{key}"
        if key in ("axis", "normal"):
            p[key] = check.vector(v, w, nonzero=True)
        elif key in ("point", "center", "apex"):
            p[key] = check.vector(v, w)
        else:
            p[key] = check.number(v, w, positive=True)
    if kind == "cone":
        p["half_angle"] = math.radians(p["half_angle"])
    try:
        return SURFACES[kind](**p)
    except ValueError as error:
        check.fail(f"{where}.{kind}", str(error))


def _features(check, table, where, mesh):
    """Ports, points and surfaces of a feature table (a spec part or a sidecar)."""
    ports, points, surfaces = {}, {}, {}
    raw_ports = table.get("ports", {})
    if raw_ports == "auto":
        ports = {name: found.port for name, found in find_ports(mesh).items()}
    else:
        for name, value in check.table(raw_ports, f"{where}.ports").items():
            w = f"{where}.ports.{name}"
            check.table(value, w)
            check.keys(value, {"origin", "axis", "up", "radius"}, w)
            for key in ("origin", "axis"):
                if key not in value:
                    check.fail(w, f"a port needs {key}")
            up = check.vector(value["up"], f"{w}.up", nonzero=True) if "up" in value else None
            if "radius" in value:
                check.number(value["radius"], f"{w}.radius", positive=True)
            try:
                ports[name] = Port.make(
                    check.vector(value["origin"], f"{w}.origin"),
                    check.vector(value["axis"], f"{w}.axis", nonzero=True),
                    up,
                )
            except ValueError as error:
                check.fail(w, str(error))
    for name, value in check.table(table.get("points", {}), f"{where}.points").items():
        points[name] = check.vector(value, f"{where}.points.{name}")
    for name, value in check.table(table.get("surfaces", {}), f"{where}.surfaces").items():
        surfaces[name] = _surface(check, value, f"{where}.surfaces.{name}")
    return ports, points, surfaces


class _Meshes:
    """Each mesh file of a spec read, checked and given its sidecar features once."""

    def __init__(self, check, base):
        self.check, self.base = check, base
        self.by_name = {}

    def get(self, name, where):
        found = self.by_name.get(name)
        if found is None:
            found = self.by_name[name] = self._load(name, where)
        return found

    def _load(self, name, where):
        check = self.check
        path = self.base / name
        problem = file_problem(path)
        if problem:
            check.fail(where, f"{problem}: {shown_path(name)}")
        try:
            mesh = load_mesh(path)
        except ValueError as error:
            check.fail(where, f"{name}: {error}")
        except Exception as error:  # trimesh raises many kinds on a corrupt file
            check.fail(where, f"cannot read mesh {name}: {type(error).__name__}: {error}")
        sidecar = path.with_name(path.stem + ".features.toml")
        features = ({}, {}, {})
        if sidecar.is_file():
            side = read_toml(sidecar)
            side_check = Checker(sidecar)
            side_check.keys(side, {"ports", "points", "surfaces"}, "")
            features = _features(side_check, side, "", mesh)
        return mesh, features


def _pose_arrays(check, tables, names):
    """``(P, 4, 4)`` start poses of parts: ``transform`` or ``position`` and ``rotation``.

    All parts are converted at once; only when that fails is each checked, for the
    message that names the first bad one.
    """
    count = len(tables)
    out = np.zeros((count, 4, 4))
    out[:] = np.eye(4)
    given = [i for i, t in enumerate(tables) if "transform" in t]
    vectors = [i for i, t in enumerate(tables) if "transform" not in t]
    for i in given:
        if "position" in tables[i] or "rotation" in tables[i]:
            check.fail(
                f"parts.{names[i]}.transform",
                "give either transform or position/rotation, not both",
            )
    if given:
        out[given] = _numbers(
            check,
            [tables[i]["transform"] for i in given],
            (4, 4),
            [f"parts.{names[i]}.transform" for i in given],
        )
        try:
            check_rigid(out[given])
        except ValueError:
            for i in given:
                try:
                    check_rigid(out[i])
                except ValueError as error:
                    check.fail(f"parts.{names[i]}.transform", str(error))
    if vectors:
        zero = [0.0, 0.0, 0.0]
        for key in ("position", "rotation"):
            raw = [tables[i].get(key, zero) for i in vectors]
            limit = MAX_MAGNITUDE if key == "position" else MAX_DEGREES
            values = _numbers(check, raw, (3,), [f"parts.{names[i]}.{key}" for i in vectors], limit)
            if key == "position":
                out[vectors, :3, 3] = values
            else:
                out[vectors, :3, :3] = exp(np.radians(values))
    return out


def _numbers(check, raw, shape, wheres, limit=MAX_MAGNITUDE):
    """Lists of numbers of one shape, each at most ``limit`` in size, as a float array
    ``(k, *shape)``, or the first error."""
    flat = raw
    for _ in shape:
        flat = list(itertools.chain.from_iterable(x if isinstance(x, list) else [x] for x in flat))
    try:
        array = np.array(raw, dtype=float)
        fine = (
            array.shape == (len(raw), *shape)
            and bool(np.isfinite(array).all())
            and bool(np.abs(array).max(initial=0.0) <= limit)
            and bool not in set(map(type, flat))
        )
    except (TypeError, ValueError):
        fine = False
    if fine:
        return array
    for value, where in zip(raw, wheres, strict=True):
        if shape == (3,):
            check.vector(value, where, limit=limit)
            continue
        if not (
            isinstance(value, list)
            and len(value) == 4
            and all(isinstance(r, list) and len(r) == 4 for r in value)
        ):
            check.fail(where, "expected a 4x4 list of lists")
        for i, row in enumerate(value):
            for j, x in enumerate(row):
                check.number(x, f"{where}[{i}][{j}]")
    raise AssertionError("a bad number was not found")


def _scale(check, table, where, units):
    """A part's ``scale``, or the ratio of its ``units`` to the assembly's; 1 by default."""
    if "scale" in table and "units" in table:
        check.fail(where, "give scale or units, not both")
    if "scale" in table:
        return float(check.number(table["scale"], f"{where}.scale", positive=True))
    if "units" not in table:
        return 1.0
    if not isinstance(table["units"], str) or table["units"] not in UNITS:
        check.fail(
            f"{where}.units", f"unknown units {show(table['units'])}; known: {', '.join(UNITS)}"
        )
    if units is None:
        check.fail(
            f"{where}.units",
            f"a part in {table['units']} needs the assembly's units at the top of the spec "
            f'(units = "mm", say)',
        )
    return UNITS[table["units"]] / UNITS[units]


def _scaled(factor, ports, points, surfaces):
    """Features in units ``factor`` times larger: origins, points and lengths scaled."""
    return (
        {n: Port(p.origin * factor, p.axis, p.up) for n, p in ports.items()},
        {n: np.asarray(p, dtype=float) * factor for n, p in points.items()},
        {n: scaled(surface, factor) for n, surface in surfaces.items()},
    )


def _parts(check, parts_table, base, units=None):
    meshes = _Meshes(check, base)
    made = _Made(check)
    scaled_meshes = {}  # (file, factor) -> the scaled mesh, shared by the parts that use it
    names, tables, parts = list(parts_table), [], []
    for name, table in parts_table.items():
        where = f"parts.{name}"
        if not NAME.match(name):
            check.fail(where, f"part name {name!r} must match [A-Za-z_][A-Za-z0-9_-]*")
        check.table(table, where)
        check.keys(table, PART_KEYS, where)
        catalogue = shape = None
        if "kind" in table:
            mesh, (ports, points, surfaces), catalogue, shape = made.get(table, where)
        else:
            if "mesh" not in table:
                check.fail(where, 'a part needs mesh = "<file>", or kind = "pipe" or "elbow"')
            if not isinstance(table["mesh"], str):
                check.fail(f"{where}.mesh", f"expected a file name, got {show(table['mesh'])}")
            stray = sorted(table.keys() & set(GENERATED_KEYS))
            if stray:
                check.fail(f"{where}.{stray[0]}", "only a part of a kind (no mesh) takes it")
            mesh, (ports, points, surfaces) = meshes.get(table["mesh"], f"{where}.mesh")
        fixed = check.boolean(table.get("fixed", False), f"{where}.fixed")
        if table.keys() & {"ports", "points", "surfaces"}:
            own_ports, own_points, own_surfaces = _features(check, table, where, mesh)
            ports = own_ports if table.get("ports") == "auto" else {**ports, **own_ports}
            points = {**points, **own_points}
            surfaces = {**surfaces, **own_surfaces}
        factor = _scale(check, table, where, units)
        if factor != 1.0 and catalogue is not None:
            check.fail(f"{where}.scale", "a part of a kind is in millimetres already")
        if factor != 1.0:
            key = (table["mesh"], factor)
            if key not in scaled_meshes:
                scaled_meshes[key] = mesh.copy().apply_scale(factor)
            mesh = scaled_meshes[key]
            ports, points, surfaces = _scaled(factor, ports, points, surfaces)
        if shape is not None and table.keys() & {"ports", "points", "surfaces"}:
            check.fail(where, "a part with a free length or angle takes no feature tables")
        tables.append(table)
        parts.append((name, mesh, fixed, ports, points, surfaces, catalogue, shape))
    poses = _pose_arrays(check, tables, names)
    return [
        Part(name, mesh, pose, *features)
        for (name, mesh, *features), pose in zip(parts, poses, strict=True)
    ], poses


def _designation(value):
    """A size or schedule as the catalogue spells it: text, a whole number as its digits."""
    return str(value) if isinstance(value, int) and not isinstance(value, bool) else value


class _Made:
    """Parts of a kind (``generated.make``), each set of parameters made once."""

    def __init__(self, check):
        self.check = check
        self.by_parameters = {}

    def get(self, table, where):
        """``(mesh, (ports, points, surfaces), parameters)`` of a part table with ``kind``."""
        check = self.check
        kind = table["kind"]
        if kind not in ("pipe", "elbow"):
            check.fail(f"{where}.kind", f"unknown kind {show(kind)}; known: pipe, elbow")
        if "mesh" in table:
            check.fail(where, "give mesh or kind, not both")
        if "size" not in table:
            check.fail(where, f'a {kind} needs size = "2" (the nominal pipe size, as text)')
        allowed = {"pipe": {"length"}, "elbow": {"radius", "angle"}}[kind]
        for key in ("length", "radius", "angle"):
            if key in table and key not in allowed:
                check.fail(f"{where}.{key}", f"a {kind} takes no {key}")
        if kind == "pipe" and "length" not in table:
            check.fail(where, "a pipe needs length = <mm>")
        field_fit = check.boolean(table.get("field_fit", False), f"{where}.field_fit")
        arguments = {
            "kind": kind,
            "size": _designation(table["size"]),
            "schedule": _designation(table.get("schedule", "40")),
        }
        name = "length" if kind == "pipe" else "angle"
        raw = table.get(name, 90.0)
        free = None
        if isinstance(raw, dict):
            free = self._free(raw, f"{where}.{name}", name)
            arguments[name] = free.shown()
        elif kind == "pipe":
            arguments["length"] = check.number(raw, f"{where}.length", positive=True)
        else:
            arguments["angle"] = check.number(raw, f"{where}.angle")
        if kind == "elbow":
            radius = table.get("radius", "long")
            if not isinstance(radius, str):
                radius = check.number(radius, f"{where}.radius", positive=True)
            arguments["radius"] = radius
        if field_fit and free is None:
            check.fail(f"{where}.field_fit", f"a field-fit part needs a free {name}")
        key = tuple(sorted((k, str(v)) for k, v in arguments.items()))
        if key not in self.by_parameters:
            try:
                self.by_parameters[key] = make(**arguments)
            except ValueError as error:
                check.fail(where, str(error))
        part = self.by_parameters[key]
        parameters = {**part.parameters, "field_fit": field_fit}
        shape = None if free is None else shape_of(part, [free], field_fit)
        return part.mesh, (dict(part.ports), {}, dict(part.surfaces)), parameters, shape

    def _free(self, table, where, name):
        """The ``Parameter`` of a free length or angle table (``free = true``, ``min``,
        ``max``, ``step``, ``start``; see ``FREE_DEFAULTS``), in the units inside."""
        check = self.check
        check.keys(table, {"free", "min", "max", "step", "start"}, where)
        if table.get("free") is not True:
            check.fail(
                where,
                "a table here is a free parameter (free = true, min, max, step); "
                "a fixed one is a number",
            )
        lower, upper, low, high = FREE_DEFAULTS[name]
        lower = check.number(table.get("min", lower), f"{where}.min")
        upper = check.number(table.get("max", upper), f"{where}.max")
        if not low < lower:
            check.fail(f"{where}.min", f"the {name} must stay above {low}, got min = {lower}")
        if not upper < high:
            check.fail(f"{where}.max", f"the {name} must stay below {high}, got max = {upper}")
        if not lower < upper:
            check.fail(f"{where}.max", f"max must be above min ({lower}), got {upper}")
        step = table.get("step")
        if step is not None:
            step = check.number(step, f"{where}.step", positive=True)
            if math.floor(upper / step) * step < lower:
                check.fail(f"{where}.step", f"no multiple of {step} lies between min and max")
        start = check.number(table.get("start", (lower + upper) / 2.0), f"{where}.start")
        if not lower <= start <= upper:
            check.fail(f"{where}.start", f"the start {start} lies outside min and max")
        unit, inside = ("mm", float) if name == "length" else ("deg", math.radians)
        return Parameter(
            name,
            inside(start),
            unit,
            True,
            inside(lower),
            inside(upper),
            None if step is None else inside(step),
        )


def load_spec(path):
    """Read and check a spec file; returns a ``Spec`` or raises ``InputError``."""
    path = Path(path)
    document = read_toml(path)
    check = Checker(path)
    check_kind(path, document, "run")
    check.keys(document, {"name", "units", "solver", "parts", "constraints"}, "")
    units = document.get("units")
    if units is not None and (not isinstance(units, str) or units not in UNITS):
        check.fail("units", f"unknown units {show(units)}; known: {', '.join(UNITS)}")
    solver = dict(check.table(document.get("solver", {}), "solver"))
    check.keys(solver, SOLVER_KEYS, "solver")
    if "method" in solver and not isinstance(solver["method"], str):
        check.fail("solver.method", f"expected a method name, got {show(solver['method'])}")
    if "tolerance" in solver:
        check.number(solver["tolerance"], "solver.tolerance", positive=True)
    if "max_seconds" in solver:
        check.number(solver["max_seconds"], "solver.max_seconds", positive=True)
    if "max_iterations" in solver:
        check.number(
            solver["max_iterations"],
            "solver.max_iterations",
            positive=True,
            integer=True,
            limit=MAX_ITERATIONS,
        )
    if "snap" in solver and check.number(solver["snap"], "solver.snap") < 0:
        check.fail("solver.snap", f"expected a distance of 0 or more, got {solver['snap']}")
    if "snap_twist" in solver:
        check.number(solver["snap_twist"], "solver.snap_twist", positive=True)
    parts_table = check.table(document.get("parts", {}), "parts")
    if not parts_table:
        check.fail("parts", "a spec needs at least one part")
    parts, poses = _parts(check, parts_table, path.parent, units)
    spec = Spec(path, str(document.get("name", path.stem)), solver, parts, poses)
    raw = document.get("constraints", [])
    if not isinstance(raw, list):
        check.fail("constraints", "expected [[constraints]] entries")
    for i, entry in enumerate(raw):
        constraint = _constraint(check, spec, entry, f"constraints[{i}]")
        constraint.index = i
        spec.constraints.append(constraint)
    return spec


def _constraint(check, spec, entry, where):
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


def _split(check, spec, reference, where):
    if not isinstance(reference, str) or "." not in reference:
        check.fail(where, f'expected "part.feature", got {show(reference)}')
    part_name, feature = reference.split(".", 1)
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
    index = spec.index.get(reference) if isinstance(reference, str) else None
    if index is None:
        names = list(spec.index)
        check.fail(
            where,
            f"unknown part {show(reference)}{suggestion(reference, names)} "
            f"(parts: {', '.join(names)})",
        )
    return spec.parts[index]


class End(NamedTuple):
    """A part's end frame as the side of a constraint (``Constraint.ends``)."""

    part: Part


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
        return math.radians(check.number(value, where))
    if kind == "count":
        return int(check.number(value, where, positive=True, integer=True))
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
