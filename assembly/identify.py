"""Which library part is this scan, and where (``assemble identify SCAN LIBRARY``).

A library is a folder of meshes (``.stl``, ``.obj``, ``.ply``, ``.off``; each named by
its stem) or a TOML manifest of ``[[parts]]`` with ``name`` and ``mesh`` (relative to
it). A cheap first pass prunes it by size: a scan, partial or whole, spans at most its
part's bounding-box diagonal (``SPAN_ABOVE`` for noise) and, seen from anywhere, at
least ``SPAN_BELOW`` of it. The ``FITS`` parts whose diagonal is nearest to the scan's
(as a partial scan's ``TYPICAL_SPAN`` of it) are fitted by ``assembly.fit.fit``, the
scan onto each part's surface (one search each, without the retries of a poor fit, so
that a scan costs at most ``FITS`` fits), and ranked by the share of scan points on it
(``inliers``). A partial scan of a short straight lies as well on a long one, so that
among the parts within ``MARGIN_INLIERS`` of the best share the one whose surface the
scan covers most comes first (``coverage``: the share of the part's surface samples
within twice the inlier distance of a scan point). ``unknown`` where the best has fewer
than ``min_inliers``; ``ambiguous`` where the second of those alike is within
``MARGIN_COVERAGE`` of the first's coverage; else ``identified``.
"""

import time
from pathlib import Path

import numpy as np
import trimesh

from assembly.part import load_mesh
from assembly.spec.checker import Checker, SpecError, read_toml

MESH_SUFFIXES = (".stl", ".obj", ".ply", ".off")
SPAN_ABOVE, SPAN_BELOW, TYPICAL_SPAN = 1.1, 0.4, 0.85
FITS = 4
MARGIN_INLIERS, MARGIN_COVERAGE = 0.02, 0.05
COVERAGE_SAMPLES = 2000


def library_of(path):
    """``[(name, mesh path)]`` of a library folder or manifest; ``SpecError`` otherwise."""
    path = Path(path)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in MESH_SUFFIXES)
        if not files:
            raise SpecError(path, "library", "the folder holds no mesh files")
        return [(p.stem, p) for p in files]
    document = read_toml(path)
    check = Checker(path)
    check.keys(document, {"parts"}, "")
    parts = document.get("parts")
    if not isinstance(parts, list) or not parts:
        check.fail("parts", "a library lists [[parts]] with name and mesh")
    out = []
    for k, entry in enumerate(parts):
        check.table(entry, f"parts[{k}]")
        check.keys(entry, {"name", "mesh"}, f"parts[{k}]")
        if not isinstance(entry.get("name"), str) or not isinstance(entry.get("mesh"), str):
            check.fail(f"parts[{k}]", "a library part has a name and a mesh file")
        mesh = path.parent / entry["mesh"]
        if not mesh.is_file():
            check.fail(f"parts[{k}].mesh", f"file not found: {entry['mesh']}")
        out.append((entry["name"], mesh))
    return out


def span(points):
    """The diagonal of the bounding box of points ``(n, 3)`` along their principal axes
    (so that it does not change as they turn)."""
    centred = points - points.mean(axis=0)
    axes = np.linalg.eigh(centred.T @ centred)[1]
    return float(np.linalg.norm(np.ptp(centred @ axes, axis=0)))


def coverage(mesh, world_from_part, points, distance, count=COVERAGE_SAMPLES):
    """The share of a part's surface (``count`` samples) at a pose that lies within
    ``distance`` of the scan's points: a longer look-alike is covered less."""
    from scipy.spatial import cKDTree

    samples, _ = trimesh.sample.sample_surface(mesh, count, seed=0)
    placed = samples @ world_from_part[:3, :3].T + world_from_part[:3, 3]
    gaps, _ = cKDTree(points).query(placed, k=1)
    return float(np.mean(gaps <= distance))


def candidates(scan_span, spans, fits=FITS):
    """Indices of the library parts to fit: within the span bounds, nearest first."""
    spans = np.asarray(spans, dtype=float)
    inside = (scan_span <= SPAN_ABOVE * spans) & (scan_span >= SPAN_BELOW * spans)
    order = np.argsort(np.abs(np.log(scan_span / (TYPICAL_SPAN * spans))), kind="stable")
    return [int(k) for k in order if inside[k]][:fits]


def identify(scan, library, k=3, samples=2000, min_inliers=0.5, fits=FITS):
    """The ranked candidates of a scan (points ``(n, 3)`` or a mesh) against a library
    ``[(name, mesh path)]``: a report dict (``status``, ``candidates`` with ``part``,
    ``inliers``, ``rms``, ``pose`` (the part's ``world_from_part`` in the scan's frame),
    ``status``; the counts of parts pruned and fitted)."""
    from assembly.fit import fit
    from assembly.part import implicit_of

    began = time.perf_counter()
    points = scan if isinstance(scan, np.ndarray) else np.asarray(scan.vertices)
    meshes = []
    for _, path in library:
        try:
            meshes.append(load_mesh(path))
        except ValueError as error:
            raise SpecError(path, "mesh", str(error)) from None
    chosen = candidates(span(points), [span(mesh.vertices) for mesh in meshes], fits)
    ranked = []
    for index in chosen:
        mesh = meshes[index]
        result = fit(scan, mesh, samples=samples, implicit=implicit_of(mesh), min_inliers=0.0)
        pose = np.linalg.inv(result.world_from_part)
        ranked.append(
            {
                "part": library[index][0],
                "inliers": result.inliers,
                "coverage": coverage(mesh, pose, points, 2.0 * result.inlier_distance),
                "rms": result.rms,
                "pose": pose.tolist(),
                "status": result.status,
            }
        )
    ranked.sort(key=lambda c: (-c["inliers"], c["rms"]))
    best_share = ranked[0]["inliers"] if ranked else 0.0
    alike = [c for c in ranked if best_share - c["inliers"] <= MARGIN_INLIERS]
    alike.sort(key=lambda c: -c["coverage"])  # of parts the scan lies on alike, the fullest
    ranked = alike + [c for c in ranked if c not in alike]
    status = "unknown"
    if ranked and ranked[0]["inliers"] >= min_inliers:
        status = "identified"
        if len(alike) > 1:
            best, second = alike[0], alike[1]
            if best["coverage"] - second["coverage"] <= MARGIN_COVERAGE:
                status = "ambiguous"
    return {
        "command": "identify",
        "status": status,
        "candidates": ranked[:k],
        "library": len(library),
        "fitted": len(chosen),
        "pruned": len(library) - len(chosen),
        "seconds": time.perf_counter() - began,
    }
