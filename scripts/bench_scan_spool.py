"""Scan to spool: how far the cuts of a spool hung on scanned flanges land from the
cuts on the true flanges, and how often the truth lies within their ± (95%).

    python scripts/bench_scan_spool.py [--seeds 10] [--noise 0.5] [--outliers 0.15]

Each seed writes a synthetic site (``assembly.pipeline.scan_site.write_site``: two
weld-neck flanges on pipe necks, a floor and boxes, seen from one scanner) and runs its
spec as ``assemble run`` does (``run_spec``): the flanges fitted into the scan, the
spool solved between them. The same spec with the flanges fixed at their true poses
gives the truth: of the travel piece (rounded to the millimetre), its solved length;
of the other pieces, their values with the travel cut as the scanned run cut it (what
they must be, that piece cut). Printed per seed: the status, the flange faces' errors,
and per free parameter the error of its value in the cut list (the travel's solved
length) and its ±; then the medians and the coverage: the share of parameters whose
truth lies within its ±.
"""

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from assembly.pipeline.run import run_spec
from assembly.pipeline.scan_site import spool_spec, write_site

TRAVEL = "travel.length"  # the piece rounded to the millimetre


def face_error(world_from_part, centre, normal):
    """``(mm, degrees)``: a fitted face centre's distance and the face normals' angle."""
    facing = np.asarray(world_from_part)[:3, :3] @ [0.0, 0.0, -1.0]
    angle = np.degrees(np.arccos(np.clip(facing @ normal, -1.0, 1.0)))
    return float(np.linalg.norm(np.asarray(world_from_part)[:3, 3] - centre)), float(angle)


def cuts(report):
    """``{parameter: (value, plus_minus)}`` of a run's report: a rounded parameter's
    solved value, every other one's as cut."""
    return {
        e["parameter"]: (e["solved"] if e["rounded"] else e["cut"], e["plus_minus"])
        for e in report["parameters"]["solved"]
    }


def truths(folder: Path, site, seed: int, scanned: dict) -> dict:
    """``{parameter: true value}`` of the spool on the site's true flanges: the travel's
    solved length, the others' with the travel cut as in the ``scanned`` report."""
    spec = folder / "truth.toml"
    spec.write_text(spool_spec(site, seed, truth=True))
    found = {
        e["parameter"]: e["solved"] for e in run_spec(spec).summary.report["parameters"]["solved"]
    }
    travel = next(e["cut"] for e in scanned["parameters"]["solved"] if e["parameter"] == TRAVEL)
    spec.write_text(spool_spec(site, seed, truth=True, travel=travel))
    held = {
        e["parameter"]: e["solved"] for e in run_spec(spec).summary.report["parameters"]["solved"]
    }
    return {name: found[name] if name == TRAVEL else held[name] for name in found}


def trial(folder: Path, seed: int, noise: float, outliers: float) -> dict:
    """One seed's site, run on the scan and on the truth."""
    spec, site = write_site(folder, seed, noise, outliers)
    began = time.perf_counter()
    scanned = run_spec(spec).summary.report
    seconds = time.perf_counter() - began
    true = truths(folder, site, seed, scanned)
    faces = [
        face_error(fit["world_from_part"], centre, normal)
        for fit, centre, normal in zip(scanned["fits"], site.centres, site.normals, strict=True)
    ]
    errors = {
        name: (abs(value - true[name]), half) for name, (value, half) in cuts(scanned).items()
    }
    return {"status": scanned["status"], "seconds": seconds, "faces": faces, "errors": errors}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--noise", type=float, default=0.5)
    parser.add_argument("--outliers", type=float, default=0.15)
    args = parser.parse_args()
    trials = []
    with tempfile.TemporaryDirectory() as scratch:
        for seed in range(args.seeds):
            result = trial(Path(scratch) / str(seed), seed, args.noise, args.outliers)
            trials.append(result)
            cells = ", ".join(
                f"{name} {error:.3f} ± {half:.3f}"
                for name, (error, half) in result["errors"].items()
            )
            faces = ", ".join(f"{mm:.2f} mm {deg:.3f}°" for mm, deg in result["faces"])
            print(
                f"seed {seed}: {result['status']}, {result['seconds']:.1f} s; "
                f"faces {faces}; {cells}"
            )
    names = list(trials[0]["errors"])
    print(
        f"{'parameter':>16s} {'median error':>13s} {'worst error':>12s} {'median ±':>9s} "
        f"{'within':>7s}"
    )
    inside = 0
    for name in names:
        error, half = np.array([t["errors"][name] for t in trials]).T
        inside += int(np.sum(error <= half))
        print(
            f"{name:>16s} {np.median(error):13.3f} {error.max():12.3f} {np.median(half):9.3f} "
            f"{int(np.sum(error <= half)):>3d}/{len(error)}"
        )
    mm, deg = np.array([face for t in trials for face in t["faces"]]).T
    print(
        f"flange faces: median {np.median(mm):.2f} mm {np.median(deg):.3f}°, "
        f"worst {mm.max():.2f} mm {deg.max():.3f}°"
    )
    converged = sum(t["status"] == "converged" for t in trials)
    print(
        f"coverage: {inside}/{len(names) * len(trials)} = {inside / (len(names) * len(trials)):.0%}"
        f" of the truths within ±; {converged}/{len(trials)} converged; median "
        f"{np.median([t['seconds'] for t in trials]):.1f} s a run"
    )


if __name__ == "__main__":
    main()
