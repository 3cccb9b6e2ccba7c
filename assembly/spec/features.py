"""Feature tables of a part or of a mesh's sidecar: ports, points and surfaces, checked.

A table holds ``ports`` (``origin``, ``axis``, optional ``up`` and ``radius``; or
``"auto"``, the pipe ends found on the mesh), ``points`` and ``surfaces`` (one of the
parametric ``energies.surfaces`` each, with its keys of ``SURFACE_KEYS``), all in part
coordinates and the mesh's units; a cone's ``half_angle`` is in degrees.
"""

import math

import numpy as np
import trimesh

from assembly.core.part import Port
from assembly.piping.ports import find_ports
from assembly.spec.checker import Checker, suggestion
from energies.surfaces import SURFACES, scaled

SURFACE_KEYS = {
    "plane": {"point", "normal"},
    "cylinder": {"point", "axis", "radius"},
    "sphere": {"center", "radius"},
    "torus": {"center", "axis", "major_radius", "minor_radius"},
    "cone": {"apex", "axis", "half_angle"},
}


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


def read_features(
    check: Checker, table: dict, where: str, mesh: trimesh.Trimesh
) -> tuple[dict, dict, dict]:
    """Ports, points and surfaces of a feature table (a spec part or a sidecar).

    Parameters
    ----------
    check : names the file in errors
    table : the part's table or the sidecar's document; keys other than ``ports``,
        ``points`` and ``surfaces`` are not read
    where : the table's key path in the file (``""`` for a whole sidecar)
    mesh : the part's mesh, part coordinates, where ``ports = "auto"`` finds its ends

    Returns
    -------
    ``(ports, points, surfaces)``: dicts by name of ``Port``, ``(3,)`` float and
    surfaces of ``energies.surfaces``, part coordinates. Raises ``InputError``.
    """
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


def scaled_features(
    factor: float, ports: dict, points: dict, surfaces: dict
) -> tuple[dict, dict, dict]:
    """Features in units ``factor`` times larger: origins, points and lengths scaled,
    directions kept; the arguments and the result as ``read_features`` gives them."""
    return (
        {n: Port(p.origin * factor, p.axis, p.up) for n, p in ports.items()},
        {n: np.asarray(p, dtype=float) * factor for n, p in points.items()},
        {n: scaled(surface, factor) for n, surface in surfaces.items()},
    )
