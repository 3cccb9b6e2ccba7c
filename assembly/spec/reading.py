"""Reading and checking a spec file: TOML to parts and typed, resolved constraint records.

Every problem with a file is a ``InputError`` naming the file, the place in it and what
is wrong, raised before anything is built, solved or written. The parts
(``assembly.spec.parts``: mesh files read once with their sidecar features, parts of
a kind, units and start poses) are read first, then each constraint is checked and
resolved against them (``assembly.spec.constraints``).
"""

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from assembly.core.limits import MAX_ITERATIONS
from assembly.core.part import Part
from assembly.spec.checker import Checker, read_toml, show
from assembly.spec.constraints import Constraint, read_constraint
from assembly.spec.kinds import check_kind
from assembly.spec.parts import NAME, POSE_KEYS, UNITS, read_parts, scale_of
from assembly.spec.placing import placing
from assembly.spec.scan_parts import Scan, ScanFit, fit_scans, is_scan_fit, read_scan, read_scan_fit

SOLVER_KEYS = frozenset(
    {
        "method",
        "tolerance",
        "max_iterations",
        "max_seconds",
        "snap",
        "snap_twist",
        "fabrication_tolerance",
        "angle_tolerance",
    }
)


@dataclass
class Spec:
    """A checked spec: parts (sharing the meshes of shared files), their start poses
    ``world_from_part (P, 4, 4)`` and the constraints in file order.

    ``path`` is the spec file, ``name`` the spec's, ``solver`` its ``[solver]`` table as
    checked (degrees and seconds as written), ``parts`` its ``Part``s in file order,
    ``constraints`` its ``Constraint``s; ``index`` maps a part's name to its place.
    ``placed`` names the parts placed from the mates (``assembly.spec.placing``),
    ``unreached`` the unposed parts no walk from a posed part reached; ``units`` is
    the spec's length unit (``None`` where it names none).
    """

    path: Path
    name: str
    solver: dict
    parts: list
    world_from_part: np.ndarray
    constraints: list = field(default_factory=list)
    placed: list = field(default_factory=list)
    unreached: list = field(default_factory=list)
    units: str | None = None
    scans: dict[str, Scan] = field(default_factory=dict)
    fits: list[ScanFit] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.index = {part.name: i for i, part in enumerate(self.parts)}

    def part(self, name: str) -> Part:
        """The part of this name."""
        return self.parts[self.index[name]]

    def add(self, entry: dict, where: str, snapped: bool = False) -> Constraint:
        """Check, resolve and append a constraint made in code (a snapped mate, say).

        ``entry`` is as a spec file gives it, ``where`` names it in errors
        (``InputError``), ``snapped`` marks a mate that snapping made.
        """
        constraint = read_constraint(Checker(self.path), self, entry, where)
        constraint.snapped = snapped
        constraint.index = len(self.constraints)
        self.constraints.append(constraint)
        return constraint


def load_spec(path: str | Path, on_fit: Callable[[ScanFit], None] | None = None) -> Spec:
    """Read and check a spec file; returns a ``Spec`` or raises ``InputError``. The
    parts that fits into scans place are fitted here, each told to ``on_fit`` as it
    ends."""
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
    for key in ("snap_twist", "fabrication_tolerance", "angle_tolerance"):
        if key in solver:
            check.number(solver[key], f"solver.{key}", positive=True)
    parts_table = check.table(document.get("parts", {}), "parts")
    if not parts_table:
        check.fail("parts", "a spec needs at least one part")
    scan_tables = {
        key: table
        for key, table in parts_table.items()
        if isinstance(table, dict) and "scan" in table
    }
    part_tables = {key: table for key, table in parts_table.items() if key not in scan_tables}
    if not part_tables:
        check.fail("parts", "a spec needs a part besides its scans")
    parts, poses = read_parts(check, part_tables, path.parent, units)
    scans = {}
    for key, table in scan_tables.items():
        if not NAME.match(key):
            check.fail(f"parts.{key}", f"part name {key!r} must match [A-Za-z_][A-Za-z0-9_-]*")
        factor = scale_of(check, table, f"parts.{key}", units)
        scans[key] = read_scan(check, key, table, path.parent, factor)
    name = check.text(document.get("name", path.stem), "name")
    spec = Spec(path, name, solver, parts, poses, units=units, scans=scans)
    raw = document.get("constraints", [])
    if not isinstance(raw, list):
        check.fail("constraints", "expected [[constraints]] entries")
    for i, entry in enumerate(raw):
        where = f"constraints[{i}]"
        if is_scan_fit(entry, scans):
            spec.fits.append(read_scan_fit(check, entry, where, scans, parts, part_tables))
            continue
        constraint = read_constraint(check, spec, entry, where)
        constraint.index = len(spec.constraints)
        spec.constraints.append(constraint)
    fitted = [f.part for f in spec.fits]
    for k, part in enumerate(fitted):
        if part in fitted[:k]:
            check.fail(spec.fits[k].where, f"part {parts[part].name!r} is fitted twice")
    spec.world_from_part[fitted] = fit_scans(spec.fits, parts, on_fit)
    posed = [
        part.fixed or bool(POSE_KEYS & table.keys())
        for part, table in zip(parts, part_tables.values(), strict=True)
    ]
    spec.world_from_part, spec.placed, spec.unreached = placing(spec, np.array(posed))
    for part, pose in zip(spec.parts, spec.world_from_part, strict=True):
        part.world_from_part = pose
    return spec
