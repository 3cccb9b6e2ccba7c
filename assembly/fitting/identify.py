"""Which library part is this scan, and where (``assemble identify SCAN LIBRARY``).

A library is a folder of meshes (``.stl``, ``.obj``, ``.ply``, ``.off``; each named by
its stem) or a TOML manifest of ``[[parts]]`` with ``name`` and ``mesh`` (relative to
it). A cheap first pass prunes it before any fit:

- by size: a scan lies on its part, so its diameter is at most the part's
  (``DIAMETER_ABOVE`` for noise), and it is taken to span at least ``DIAMETER_BELOW`` of
  it (a scan of less is a fragment, not a part);
- by shape: of the parts left, the ``SCREENS`` whose shape signature
  (``assembly.fitting.signature``: the distribution of local surface variation at radii in
  absolute units) is nearest to the scan's are screened.

A screen is the first rounds of a fit's search (``assembly.fitting.screening.screen``: every
candidate rotation, on 81 and then 100 scan points); it gives the share of those
points on the part (``inliers``) and the part's ``coverage`` at its best pose (the
share of the part's surface samples within twice the inlier distance of a scan point).
The ``FITS`` best screened go on to the rest of their fit (``fit(..., screened=...)``,
the same fit as from the start, without the retries of a poor fit), so that a scan
costs about ``SCREENS`` screens and ``FITS`` fits. Screens are fitted in the order of
their inlier share, the most covered first among those within ``MARGIN_INLIERS`` of the
best (``screen_order``). Fits are ranked by likelihood (``scored``, ``ranked``): how well
the scan's distances to each part match the scan's noise (estimated from them), with
coverage as a weight. ``unknown`` where the
best fit has fewer than ``min_inliers``; ``ambiguous`` where the second's score is within
``MARGIN_SCORE`` of the first's; else ``identified``. A library part's samples and
signature are made once per process and mesh (``assembly.core.part.derived``).
"""

import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import trimesh

from assembly.core.errors import InputError, shown_path
from assembly.core.limits import file_problem
from assembly.core.part import derived, load_mesh
from assembly.core.status import Status
from assembly.fitting.signature import HIGH, LOW, diameter, distance, radius_indices, signature
from assembly.spec.checker import Checker, read_toml
from energies.losses import robust_scale
from energies.tolerances import ROBUST_SCALE_FLOOR

MESH_SUFFIXES = (".stl", ".obj", ".ply", ".off")
DIAMETER_ABOVE, DIAMETER_BELOW = 1.05, 0.6
SCREENS, FITS = 5, 2
SIGNATURE_SAMPLES = 4000
NOISE_TRUNCATION = 3.0  # noise deviations: a point farther from a part is an outlier to it
COVERAGE_WEIGHT = 1.0  # the score of a part's whole surface covered, in misfit units
MARGIN_SCORE = 0.05  # parts whose scores are within this of the best are alike
MARGIN_INLIERS = 0.02  # screens within this share of the best are fitted by coverage


def library_of(path: str | Path) -> list[tuple[str, Path]]:
    """``[(name, mesh path)]`` of a library folder or manifest; ``InputError`` otherwise."""
    path = Path(path)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in MESH_SUFFIXES)
        if not files:
            raise InputError(path, "library", "the folder holds no mesh files")
        named = {}
        for file in files:
            if file.stem in named:
                raise InputError(
                    path,
                    "library",
                    f"{named[file.stem].name} and {file.name} share the name {file.stem}",
                )
            named[file.stem] = file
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
        problem = file_problem(mesh)
        if problem:
            check.fail(f"parts[{k}].mesh", f"{problem}: {shown_path(entry['mesh'])}")
        names = [name for name, _ in out]
        if entry["name"] in names:
            check.fail(
                f"parts[{k}].name",
                f"{entry['name']!r} names parts[{names.index(entry['name'])}] already",
            )
        out.append((entry["name"], mesh))
    return out


class Described(NamedTuple):
    """A surface as the first pass sees it: ``points (n, 3)``, their ``diameter`` and
    their ``signature`` (``assembly.fitting.signature``) at ``radii`` indices."""

    points: np.ndarray
    diameter: float
    signature: dict


def described(points: np.ndarray, low: float, high: float) -> Described:
    """``Described`` of ``points (n, 3)`` (any frame), its signature at radii from
    ``low`` to ``high`` of its diameter."""
    size = diameter(points)
    if not size > 0:  # a scan of one point, many times over: no part it could be
        return Described(points, 0.0, {})
    return Described(points, size, signature(points, radius_indices(low * size, high * size)))


def described_part(mesh: trimesh.Trimesh) -> Described:
    """``Described`` of a library part: ``SIGNATURE_SAMPLES`` area-weighted samples, its
    signature on the radii that are compared (``LOW`` to ``HIGH`` of its diameter)."""
    points = mesh.sample(SIGNATURE_SAMPLES, seed=np.random.default_rng(0))
    return described(points, LOW, HIGH)


def described_scan(points: np.ndarray) -> Described:
    """``Described`` of a scan's points ``(n, 3)``, on the radii of every part its size
    admits."""
    return described(points, LOW / DIAMETER_ABOVE, HIGH / DIAMETER_BELOW)


def coverage(
    surface: np.ndarray, world_from_part: np.ndarray, points: np.ndarray, distance: float
) -> float:
    """The share of a part's surface samples that lie near the scan at a pose: a longer
    look-alike is covered less.

    Parameters
    ----------
    surface : (s, 3) float, the part's surface samples, part frame
    world_from_part : (4, 4) float, the part's pose in the scan's frame
    points : (n, 3) float, the scan, its frame
    distance : a sample within this of a scan point (scan units) is covered
    """
    from scipy.spatial import cKDTree

    placed = surface @ world_from_part[:3, :3].T + world_from_part[:3, 3]
    gaps, _ = cKDTree(points).query(placed, k=1)
    return float(np.mean(gaps <= distance))


def candidates(scan: Described, parts: list[Described], count: int = SCREENS) -> list[int]:
    """Indices of the ``count`` library parts to screen, nearest signature first: of
    ``parts`` (``Described``), those whose diameter admits the ``scan``'s (``Described``)."""
    admitted = [
        k
        for k, part in enumerate(parts)
        if DIAMETER_BELOW * part.diameter <= scan.diameter <= DIAMETER_ABOVE * part.diameter
    ]
    gaps = [distance(scan.signature, parts[k].signature) for k in admitted]
    return [admitted[k] for k in np.argsort(gaps, kind="stable")][:count]


def scored(entries: list[dict], distances: list[np.ndarray], floor: float) -> None:
    """Give each entry its ``noise``, ``misfit`` and ``score`` from the distances of the
    scan's points to its part at its pose.

    ``noise`` is the robust scale of its distances (``energies.losses.robust_scale``,
    scan units). The scan's noise is the least of them (the part the scan is of fits it
    to its noise; a look-alike adds its misfit), at least ``floor``. ``misfit`` is the
    mean of ``min((d / noise)^2, NOISE_TRUNCATION^2)`` over the points, in that common
    noise: the negative log-likelihood of the points under Gaussian noise with outliers
    spread evenly, up to a constant. ``score`` is the misfit less ``COVERAGE_WEIGHT``
    times the ``coverage``: among parts the scan lies on alike (a partial scan of a
    short straight lies as well on a long one) the more covered is the better, but no
    coverage outweighs residuals ``sqrt(2)`` times the noise (a misfit higher by 1).
    """
    noises = [float(robust_scale(d, floor)) for d in distances]
    noise = min(noises, default=floor)
    for entry, gaps, own in zip(entries, distances, noises, strict=True):
        misfit = float(np.mean(np.minimum((gaps / noise) ** 2, NOISE_TRUNCATION**2)))
        entry.update(noise=own, misfit=misfit, score=misfit - COVERAGE_WEIGHT * entry["coverage"])


def screen_order(entries: list[dict]) -> list[dict]:
    """Screened entries (dicts with ``inliers`` and ``coverage``) in the order they are
    fitted: by inlier share, except that among those within ``MARGIN_INLIERS`` of the
    best share the most covered comes first. A screen's pose is rough (it fits 81, then 100, of the
    scan's points), so its inlier share, not its residuals, tells which parts to fit."""
    entries = sorted(entries, key=lambda c: -c["inliers"])
    best_share = entries[0]["inliers"] if entries else 0.0
    alike = [c for c in entries if best_share - c["inliers"] <= MARGIN_INLIERS]
    alike.sort(key=lambda c: -c["coverage"])
    return alike + [c for c in entries if c not in alike]


def ranked(entries: list[dict]) -> tuple[list[dict], list[dict]]:
    """Entries (dicts with a ``score``, ``scored``) best first, and the ones within
    ``MARGIN_SCORE`` of the best."""
    entries = sorted(entries, key=lambda c: c["score"])
    best = entries[0]["score"] if entries else 0.0
    return entries, [c for c in entries if c["score"] - best <= MARGIN_SCORE]


def _distances(points, world_from_scan, implicit):
    """``(n,)``: the distances of the scan's ``points (n, 3)`` to the part, the scan
    placed in the part's frame by ``world_from_scan (4, 4)``."""
    placed = points @ world_from_scan[:3, :3].T + world_from_scan[:3, 3]
    return np.asarray(implicit.implicit(placed)[0], dtype=float)


def identify(
    scan: np.ndarray | trimesh.Trimesh,
    library: list[tuple[str, Path]],
    k: int = 3,
    samples: int = 2000,
    min_inliers: float = 0.5,
    screens: int = SCREENS,
    fits: int = FITS,
    on_stage: Callable[[str], None] | None = None,
) -> dict:
    """The ranked candidates of a scan against a library.

    Parameters
    ----------
    scan : (n, 3) float points, or a mesh (then ``samples`` of it), the scan's frame
    library : ``[(name, mesh path)]`` (``library_of``)
    k : the candidates reported, at most
    samples : of a scan given as a mesh
    min_inliers : the least inlier share of an ``identified`` scan
    screens, fits : the library parts screened and then fitted, at most
    on_stage : where given, told each stage (a line) as it ends

    Returns
    -------
    A report dict: ``status``; ``candidates`` with ``part``, ``inliers``, ``coverage``,
    ``rms`` (scan units), ``pose`` (the part's ``world_from_part`` in the scan's frame,
    a 4x4 list) and ``status``; the counts of parts pruned, screened and fitted, and
    the ``seconds`` taken.
    """
    from assembly.core.part import implicit_of
    from assembly.fitting.fit import fit
    from assembly.fitting.screening import screen

    began = time.perf_counter()
    points = scan
    if not isinstance(scan, np.ndarray):
        points = scan.sample(int(samples), seed=np.random.default_rng(0))
    meshes = []
    for _, path in library:
        try:
            meshes.append(load_mesh(path))
        except ValueError as error:
            raise InputError(path, "mesh", str(error)) from None
    parts = [derived(mesh, described_part) for mesh in meshes]
    scan_described = described_scan(points)
    floor = ROBUST_SCALE_FLOOR * scan_described.diameter
    chosen = candidates(scan_described, parts, screens)
    tell = on_stage or (lambda line: None)
    tell(f"described {len(library)} library parts")
    screened = []
    for index in chosen:
        mesh = meshes[index]
        first = screen(points, mesh, implicit_of(mesh))
        pose = np.linalg.inv(first.poses[0])
        near = 2.0 * first.inlier_distance
        screened.append(
            {
                "index": index,
                "screen": first,
                "inliers": first.inliers,
                "coverage": coverage(parts[index].points, pose, points, near),
            }
        )
    tell(f"screened {len(chosen)} of {len(library)} parts")
    results, gaps = [], []
    for entry in screen_order(screened)[:fits]:
        mesh = meshes[entry["index"]]
        result = fit(
            points, mesh, implicit=implicit_of(mesh), min_inliers=0.0, screened=entry["screen"]
        )
        pose = np.linalg.inv(result.world_from_part)
        results.append(
            {
                "part": library[entry["index"]][0],
                "inliers": result.inliers,
                "coverage": coverage(
                    parts[entry["index"]].points, pose, points, 2.0 * result.inlier_distance
                ),
                "rms": result.rms,
                "pose": pose.tolist(),
                "status": result.status,
            }
        )
        gaps.append(_distances(points, result.world_from_part, implicit_of(mesh)))
        tell(f"fitted {results[-1]['part']}")
    scored(results, gaps, floor)
    results, alike = ranked(results)
    status = Status.UNKNOWN
    if results and results[0]["inliers"] >= min_inliers:
        status = Status.AMBIGUOUS if len(alike) > 1 else Status.IDENTIFIED
    return {
        "command": "identify",
        "status": status,
        "candidates": results[:k],
        "library": len(library),
        "screened": len(chosen),
        "fitted": len(results),
        "pruned": len(library) - len(chosen),
        "seconds": time.perf_counter() - began,
    }
