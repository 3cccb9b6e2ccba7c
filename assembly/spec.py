"""Assembly spec files (TOML, see SPEC.md): reading, checking, and building the problem.

Every problem with a file is a ``SpecError`` naming the file, the place in it and what
is wrong, raised before anything is solved or written. Feature sidecars
``<mesh stem>.features.toml`` beside a mesh are read first; the spec's own tables
override them. ``ports = "auto"`` (in either) finds the pipe ends of the mesh.
"""

import difflib
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from assembly.part import Part, Port, load_mesh
from assembly.ports import find_ports
from assembly.problem import Problem
from energies.rotations import exp, matrix_from_pose, pose_from_matrix
from energies.surfaces import SURFACES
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

NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_-]*\Z")
COMMON_KEYS = {"type", "weight", "hard"}
CONSTRAINT_KEYS = {
    "point_to_fixed": {"point", "target"},
    "point_to_point": {"a", "b"},
    "mate": {"a", "b", "twist"},
    "point_on_surface": {"point", "surface"},
    "surface_contact": {"a", "b", "normal_weight"},
    "fit": {"part", "target", "samples"},
    "no_penetration": {"a", "b", "samples", "margin"},
    "axis_parallel": {"a", "b"},
    "distance": {"a", "b", "value"},
}
REQUIRED_KEYS = {
    "point_to_fixed": {"point", "target"},
    "point_to_point": {"a", "b"},
    "mate": {"a", "b"},
    "point_on_surface": {"point", "surface"},
    "surface_contact": {"a", "b"},
    "fit": {"part", "target"},
    "no_penetration": {"a", "b"},
    "axis_parallel": {"a", "b"},
    "distance": {"a", "b", "value"},
}
SOLVER_KEYS = {"method", "tolerance", "max_iterations", "snap"}
PART_KEYS = {"mesh", "fixed", "position", "rotation", "transform", "ports", "points", "surfaces"}
SURFACE_KEYS = {
    "plane": {"point", "normal"},
    "cylinder": {"point", "axis", "radius"},
    "sphere": {"center", "radius"},
    "torus": {"center", "axis", "major_radius", "minor_radius"},
    "cone": {"apex", "axis", "half_angle"},
}
DEFAULT_SAMPLES = 2000


class SpecError(Exception):
    """A bad input: ``file: where: what``."""

    def __init__(self, file, where, what):
        super().__init__(f"{file}: {where}: {what}")
        self.file, self.where, self.what = str(file), where, what


def suggestion(word, choices):
    close = difflib.get_close_matches(str(word), list(choices), n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


@dataclass
class Constraint:
    """One ``[[constraints]]`` entry, checked; ``where`` names it in messages."""

    type: str
    keys: dict
    where: str
    weight: float = 1.0
    hard: bool = False
    snapped: bool = False
    resolved: dict = field(default_factory=dict)


@dataclass
class Spec:
    path: Path
    name: str
    solver: dict
    parts: list
    constraints: list = field(default_factory=list)

    def part(self, name):
        return self.parts[[p.name for p in self.parts].index(name)]

    def add(self, constraint):
        """Check and append a constraint made in code (a snapped mate, say)."""
        resolve(Checker(self.path), self, constraint)
        self.constraints.append(constraint)


class Checker:
    """Type checks that name the file and the place."""

    def __init__(self, path):
        self.path = path

    def fail(self, where, what):
        raise SpecError(self.path, where, what)

    def number(self, value, where, positive=False, integer=False):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(where, f"expected a number, got {_show(value)}")
        if not math.isfinite(value):
            self.fail(where, f"expected a finite number, got {value}")
        if integer and not isinstance(value, int):
            self.fail(where, f"expected a whole number, got {value}")
        if positive and value <= 0:
            self.fail(where, f"expected a positive number, got {value}")
        return value

    def vector(self, value, where, nonzero=False):
        if not isinstance(value, list) or len(value) != 3:
            self.fail(where, f"expected a list of 3 numbers, got {_show(value)}")
        out = np.array([self.number(x, f"{where}[{i}]") for i, x in enumerate(value)], dtype=float)
        if nonzero and np.linalg.norm(out) < 1e-12:
            self.fail(where, "a direction must not have zero length")
        return out

    def boolean(self, value, where):
        if not isinstance(value, bool):
            self.fail(where, f"expected true or false, got {_show(value)}")
        return value

    def table(self, value, where):
        if not isinstance(value, dict):
            self.fail(where, f"expected a table, got {_show(value)}")
        return value

    def keys(self, table, allowed, where):
        for key in table:
            if key not in allowed:
                self.fail(
                    f"{where}.{key}" if where else key,
                    f"unknown key {key!r}{suggestion(key, allowed)} "
                    f"(known: {', '.join(sorted(allowed))})",
                )


def _show(value):
    text = repr(value)
    return text if len(text) < 40 else text[:37] + "..."


def read_toml(path):
    """The TOML document of a file; a SpecError with its line when it does not parse."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise SpecError(path, "file", "not found") from None
    except (OSError, UnicodeDecodeError) as error:
        raise SpecError(path, "file", f"cannot read: {error}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        message = str(error)
        found = re.search(r"\(at line (\d+), column (\d+)\)", message)
        where = f"line {found.group(1)}" if found else "file"
        what = re.sub(r"\s*\(at line.*\)", "", message)
        twice = re.match(r"Cannot declare \('parts', '([^']+)'\) twice", what)
        if twice:
            what = f"part {twice.group(1)!r} is declared twice (part names must be unique)"
        raise SpecError(path, where, f"invalid TOML: {what}") from None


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


def _pose(check, table, where):
    if "transform" in table:
        if "position" in table or "rotation" in table:
            check.fail(f"{where}.transform", "give either transform or position/rotation, not both")
        m = table["transform"]
        if not (
            isinstance(m, list)
            and len(m) == 4
            and all(isinstance(r, list) and len(r) == 4 for r in m)
        ):
            check.fail(f"{where}.transform", "expected a 4x4 list of lists")
        matrix = np.array(
            [
                [check.number(x, f"{where}.transform[{i}][{j}]") for j, x in enumerate(r)]
                for i, r in enumerate(m)
            ]
        )
        try:
            pose_from_matrix(matrix)
        except ValueError as error:
            check.fail(f"{where}.transform", str(error))
        return matrix
    position = check.vector(table.get("position", [0.0, 0.0, 0.0]), f"{where}.position")
    rotation = check.vector(table.get("rotation", [0.0, 0.0, 0.0]), f"{where}.rotation")
    return matrix_from_pose(exp(np.radians(rotation)), position)


def _part(check, name, table, base):
    where = f"parts.{name}"
    if not NAME.match(name):
        check.fail(where, f"part name {name!r} must match [A-Za-z_][A-Za-z0-9_-]*")
    check.table(table, where)
    check.keys(table, PART_KEYS, where)
    if "mesh" not in table:
        check.fail(where, 'a part needs mesh = "<file>"')
    if not isinstance(table["mesh"], str):
        check.fail(f"{where}.mesh", f"expected a file name, got {_show(table['mesh'])}")
    mesh_path = (base / table["mesh"]).resolve()
    if not mesh_path.is_file():
        check.fail(f"{where}.mesh", f"file not found: {table['mesh']}")
    try:
        mesh = load_mesh(mesh_path)
    except ValueError as error:
        check.fail(f"{where}.mesh", f"{table['mesh']}: {error}")
    except Exception as error:  # trimesh raises many kinds on a corrupt file
        check.fail(
            f"{where}.mesh", f"cannot read mesh {table['mesh']}: {type(error).__name__}: {error}"
        )
    fixed = check.boolean(table.get("fixed", False), f"{where}.fixed")
    pose = _pose(check, table, where)
    ports, points, surfaces = {}, {}, {}
    sidecar = mesh_path.with_name(mesh_path.stem + ".features.toml")
    if sidecar.is_file():
        side = read_toml(sidecar)
        side_check = Checker(sidecar)
        side_check.keys(side, {"ports", "points", "surfaces"}, "")
        ports, points, surfaces = _features(side_check, side, "", mesh)
    own_ports, own_points, own_surfaces = _features(check, table, where, mesh)
    if table.get("ports") == "auto":
        ports = own_ports
    else:
        ports.update(own_ports)
    points.update(own_points)
    surfaces.update(own_surfaces)
    return Part(
        name, mesh, world_from_part=pose, fixed=fixed, ports=ports, points=points, surfaces=surfaces
    )


def load_spec(path):
    """Read and check a spec file; returns a ``Spec`` or raises ``SpecError``."""
    path = Path(path)
    document = read_toml(path)
    check = Checker(path)
    check.keys(document, {"name", "solver", "parts", "constraints"}, "")
    solver = dict(check.table(document.get("solver", {}), "solver"))
    check.keys(solver, SOLVER_KEYS, "solver")
    if "method" in solver and not isinstance(solver["method"], str):
        check.fail("solver.method", f"expected a method name, got {_show(solver['method'])}")
    if "tolerance" in solver:
        check.number(solver["tolerance"], "solver.tolerance", positive=True)
    if "max_iterations" in solver:
        check.number(solver["max_iterations"], "solver.max_iterations", positive=True, integer=True)
    if "snap" in solver:
        check.number(solver["snap"], "solver.snap")
    parts_table = check.table(document.get("parts", {}), "parts")
    if not parts_table:
        check.fail("parts", "a spec needs at least one part")
    parts = [_part(check, name, table, path.parent) for name, table in parts_table.items()]
    spec = Spec(path, str(document.get("name", path.stem)), solver, parts)
    raw = document.get("constraints", [])
    if not isinstance(raw, list):
        check.fail("constraints", "expected [[constraints]] entries")
    for i, entry in enumerate(raw):
        spec.constraints.append(_constraint(check, spec, entry, f"constraints[{i}]"))
    return spec


def _constraint(check, spec, entry, where):
    check.table(entry, where)
    kind = entry.get("type")
    if kind is None:
        check.fail(where, 'a constraint needs type = "..."')
    if kind not in CONSTRAINT_KEYS:
        check.fail(
            f"{where}.type",
            f"unknown constraint type {kind!r}{suggestion(kind, CONSTRAINT_KEYS)} "
            f"(known: {', '.join(CONSTRAINT_KEYS)})",
        )
    check.keys(entry, CONSTRAINT_KEYS[kind] | COMMON_KEYS, where)
    missing = REQUIRED_KEYS[kind] - set(entry)
    if missing:
        check.fail(where, f"{kind} needs {', '.join(sorted(missing))}")
    weight = check.number(entry.get("weight", 1.0), f"{where}.weight")
    if weight < 0:
        check.fail(f"{where}.weight", "a weight must not be negative")
    hard = check.boolean(entry.get("hard", False), f"{where}.hard")
    constraint = Constraint(
        kind, {k: v for k, v in entry.items() if k not in COMMON_KEYS}, where, float(weight), hard
    )
    resolve(check, spec, constraint)
    return constraint


def _split(check, spec, reference, where):
    if not isinstance(reference, str) or "." not in reference:
        check.fail(where, f'expected "part.feature", got {_show(reference)}')
    part_name, feature = reference.split(".", 1)
    names = [p.name for p in spec.parts]
    if part_name not in names:
        check.fail(
            where,
            f"unknown part {part_name!r}{suggestion(part_name, names)} (parts: {', '.join(names)})",
        )
    return spec.part(part_name), feature


def _feature(check, spec, reference, where, kinds):
    """``(part, value)`` of a reference to a feature of one of ``kinds``."""
    part, name = _split(check, spec, reference, where)
    tables = {"port": part.ports, "point": {**part.points}, "surface": {**part.surfaces}}
    if "point" in kinds:
        tables["point"].update({k: p.origin for k, p in part.ports.items()})
    if "surface" in kinds:
        tables["surface"].setdefault("mesh", None)
    known = sorted({n for kind in kinds for n in tables[kind]})
    for kind in kinds:
        if name in tables[kind]:
            return part, (part.surface(name) if kind == "surface" else tables[kind][name])
    what = " or ".join(kinds)
    check.fail(
        where,
        f"part {part.name!r} has no {what} {name!r}{suggestion(name, known)} "
        f"({what}s: {', '.join(known) or 'none'})",
    )


def _part_reference(check, spec, reference, where):
    names = [p.name for p in spec.parts]
    if not isinstance(reference, str) or reference not in names:
        check.fail(
            where,
            f"unknown part {_show(reference)}{suggestion(reference, names)} "
            f"(parts: {', '.join(names)})",
        )
    return spec.part(reference)


def resolve(check, spec, c):
    """Check the references and numbers of a constraint and keep what they resolve to."""
    k, w = c.keys, c.where
    r = {}
    if c.type == "point_to_fixed":
        r["a"] = _feature(check, spec, k["point"], f"{w}.point", ["point"])
        r["target"] = check.vector(k["target"], f"{w}.target")
    elif c.type in ("point_to_point", "distance"):
        r["a"] = _feature(check, spec, k["a"], f"{w}.a", ["point"])
        r["b"] = _feature(check, spec, k["b"], f"{w}.b", ["point"])
        if c.type == "distance":
            r["value"] = check.number(k["value"], f"{w}.value")
    elif c.type == "mate":
        r["a"] = _feature(check, spec, k["a"], f"{w}.a", ["port"])
        r["b"] = _feature(check, spec, k["b"], f"{w}.b", ["port"])
        if "twist" in k:
            r["twist"] = math.radians(check.number(k["twist"], f"{w}.twist"))
            for side in ("a", "b"):
                if r[side][1].up is None:
                    check.fail(
                        f"{w}.twist", f"port {k[side]!r} has no up vector to measure twist by"
                    )
    elif c.type == "point_on_surface":
        r["a"] = _feature(check, spec, k["point"], f"{w}.point", ["point"])
        r["b"] = _feature(check, spec, k["surface"], f"{w}.surface", ["surface"])
    elif c.type == "surface_contact":
        r["a"] = _feature(check, spec, k["a"], f"{w}.a", ["surface"])
        r["b"] = _feature(check, spec, k["b"], f"{w}.b", ["surface"])
        if hasattr(r["a"][1], "query"):
            if hasattr(r["b"][1], "query"):
                check.fail(w, "surface_contact needs a parametric surface on one side at least")
            r["a"], r["b"] = r["b"], r["a"]
        r["normal_weight"] = check.number(k.get("normal_weight", 1.0), f"{w}.normal_weight")
    elif c.type in ("fit", "no_penetration"):
        first, second = ("part", "target") if c.type == "fit" else ("a", "b")
        r["a"] = (_part_reference(check, spec, k[first], f"{w}.{first}"), None)
        if c.type == "fit":
            r["b"] = _feature(check, spec, k["target"], f"{w}.target", ["surface"])
        else:
            part = _part_reference(check, spec, k["b"], f"{w}.b")
            r["b"] = (part, part.implicit)
            r["margin"] = check.number(k.get("margin", 0.0), f"{w}.margin")
        r["samples"] = check.number(
            k.get("samples", DEFAULT_SAMPLES), f"{w}.samples", positive=True, integer=True
        )
    elif c.type == "axis_parallel":
        for side in ("a", "b"):
            if isinstance(k[side], list):
                r[side] = (None, check.vector(k[side], f"{w}.{side}", nonzero=True))
            else:
                part, port = _feature(check, spec, k[side], f"{w}.{side}", ["port"])
                r[side] = (part, port.axis)
    if "a" in r and "b" in r and r["a"][0] is not None and r["a"][0] is r["b"][0]:
        check.fail(w, f"both sides are on part {r['a'][0].name!r}")
    c.resolved = r


def build_problem(spec):
    """The ``Problem`` of a spec and, per constraint, the index of its binding."""
    problem = Problem(spec.parts)
    slots = []
    rng = np.random.default_rng(0)
    for c in spec.constraints:
        r = c.resolved
        names = [r[s][0].name if r[s][0] is not None else None for s in ("a", "b") if s in r]
        uv = ()
        if c.type == "point_to_fixed":
            term = PointToFixed(r["a"][1], r["target"])
        elif c.type == "point_to_point":
            term = PointToPoint(r["a"][1], r["b"][1])
        elif c.type == "distance":
            term = Distance(r["a"][1], r["b"][1], r["value"])
        elif c.type == "mate":
            pa, pb = r["a"][1], r["b"][1]
            twist = (pa.up, pb.up, r["twist"]) if "twist" in r else ()
            term = Mate(pa.origin, pa.axis, pb.origin, pb.axis, *twist)
        elif c.type == "point_on_surface":
            term = PointOnSurface(r["a"][1], r["b"][1].implicit)
        elif c.type == "fit":
            samples = r["a"][0].mesh.sample(int(r["samples"]), seed=rng)
            term = PointOnSurface(samples, r["b"][1].implicit)
        elif c.type == "no_penetration":
            samples = r["a"][0].mesh.sample(int(r["samples"]), seed=rng)
            term = NoPenetration(samples, r["b"][1].implicit, r["margin"])
        elif c.type == "axis_parallel":
            term = AxisParallel(r["a"][1], r["b"][1])
        elif c.type == "surface_contact":
            term = SurfaceContact(r["a"][1], r["b"][1], r["normal_weight"])
            uv = _contact_start(r)
        binding = problem.add(
            term, names, weight=c.weight, hard=c.hard, uv=uv, label=f"{c.where} {c.type}"
        )
        slots.append(len(problem.bindings) - 1)
        assert problem.bindings[-1] is binding
    return problem, slots


def _contact_start(r):
    """Starting (u, v) of a sliding contact: each surface's point nearest the other part."""
    (part_a, surface_a), (part_b, surface_b) = r["a"], r["b"]
    a_from_b = np.linalg.inv(part_a.world_from_part) @ part_b.world_from_part
    centre_b = part_b.mesh.bounds.mean(axis=0)
    uv_a = surface_a.project((a_from_b[:3, :3] @ centre_b + a_from_b[:3, 3])[None])
    if hasattr(surface_b, "query"):
        return (uv_a,)
    point_a = surface_a.evaluate(uv_a).point[0]
    b_from_a = np.linalg.inv(a_from_b)
    uv_b = surface_b.project((b_from_a[:3, :3] @ point_a + b_from_a[:3, 3])[None])
    return (uv_a, uv_b)
