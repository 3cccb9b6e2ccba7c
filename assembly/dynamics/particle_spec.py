"""Spacetime spec files (TOML, see SPEC.md): ``[particle]``, ``[time]``, ``[[constraints]]``."""

import os
from pathlib import Path

import numpy as np

from assembly.core.errors import shown_path
from assembly.core.limits import MAX_TIME_SAMPLES, file_problem
from assembly.core.part import load_mesh
from assembly.dynamics.particle import Particle
from assembly.spec import Checker, read_toml, suggestion
from assembly.spec.checker import show
from assembly.spec.kinds import check_kind
from energies.implicit import MeshImplicit

CONSTRAINT_KEYS = {
    "position": {"time", "value"},
    "velocity": {"time", "value"},
    "above_plane": {"point", "normal"},
    "avoid_sphere": {"center", "radius"},
    "avoid_mesh": {"mesh", "margin"},
}
REQUIRED = {
    "position": {"time", "value"},
    "velocity": {"time", "value"},
    "above_plane": {"point", "normal"},
    "avoid_sphere": {"center", "radius"},
    "avoid_mesh": {"mesh"},
}


def load_spacetime(path: str | os.PathLike[str]) -> Particle:
    """A checked ``Particle`` problem from a spec file; ``InputError`` on bad input."""
    path = Path(path)
    document = read_toml(path)
    check = Checker(path)
    check_kind(path, document, "spacetime")
    check.keys(document, {"name", "particle", "time", "constraints"}, "")
    particle = check.table(document.get("particle", {}), "particle")
    check.keys(particle, {"mass", "gravity"}, "particle")
    span = check.table(document.get("time", {}), "time")
    check.keys(span, {"start", "end", "samples"}, "time")
    problem = Particle(
        mass=check.number(particle.get("mass", 1.0), "particle.mass", positive=True),
        gravity=tuple(check.vector(particle.get("gravity", [0.0, 0.0, -9.81]), "particle.gravity")),
        start=check.number(span.get("start", 0.0), "time.start"),
        end=check.number(span.get("end", 1.0), "time.end"),
        samples=check.number(
            span.get("samples", 101),
            "time.samples",
            positive=True,
            integer=True,
            limit=MAX_TIME_SAMPLES,
        ),
    )
    if problem.end <= problem.start:
        check.fail("time.end", f"must be after time.start ({problem.start})")
    if problem.samples < 3:
        check.fail("time.samples", "a trajectory needs at least 3 samples")
    entries = document.get("constraints", [])
    if not isinstance(entries, list):
        check.fail("constraints", "expected [[constraints]] entries")
    for i, entry in enumerate(entries):
        _constraint(check, problem, path, entry, f"constraints[{i}]")
    return problem


def _constraint(check, problem, path, entry, where):
    check.table(entry, where)
    kind = entry.get("type")
    if not isinstance(kind, str) or kind not in CONSTRAINT_KEYS:
        check.fail(
            f"{where}.type",
            f"unknown constraint type {show(kind)}{suggestion(kind, CONSTRAINT_KEYS)} "
            f"(known: {', '.join(CONSTRAINT_KEYS)})",
        )
    check.keys(entry, CONSTRAINT_KEYS[kind] | {"type"}, where)
    missing = REQUIRED[kind] - set(entry)
    if missing:
        check.fail(where, f"{kind} needs {', '.join(sorted(missing))}")
    if kind in ("position", "velocity"):
        t = check.number(entry["time"], f"{where}.time")
        if not problem.start <= t <= problem.end:
            check.fail(f"{where}.time", f"{t} lies outside [{problem.start}, {problem.end}]")
        value = check.vector(entry["value"], f"{where}.value")
        (problem.positions if kind == "position" else problem.velocities).append((t, value))
    elif kind == "above_plane":
        normal = check.vector(entry["normal"], f"{where}.normal", nonzero=True)
        problem.planes.append(
            (check.vector(entry["point"], f"{where}.point"), normal / np.linalg.norm(normal))
        )
    elif kind == "avoid_sphere":
        problem.spheres.append(
            (
                check.vector(entry["center"], f"{where}.center"),
                check.number(entry["radius"], f"{where}.radius", positive=True),
            )
        )
    else:
        if not isinstance(entry["mesh"], str):
            check.fail(f"{where}.mesh", "expected a file name")
        mesh_path = path.parent / entry["mesh"]
        unreadable = file_problem(mesh_path)
        if unreadable:
            check.fail(f"{where}.mesh", f"{unreadable}: {shown_path(entry['mesh'])}")
        try:
            mesh = load_mesh(mesh_path)
        except Exception as error:  # trimesh raises many kinds on a corrupt file
            check.fail(f"{where}.mesh", f"cannot read mesh {entry['mesh']}: {error}")
        margin = check.number(entry.get("margin", 0.0), f"{where}.margin")
        problem.meshes.append((MeshImplicit(mesh), margin))
