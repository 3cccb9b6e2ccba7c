"""Scan to spool: how far the cuts of a spool hung on scanned flanges land from the
cuts on the true flanges, and how often the truth lies within their ± (95%).

    python scripts/bench_scan_spool.py [--seeds 10] [--noise 0.5] [--outliers 0.15]

Each seed writes a synthetic site (``assembly.pipeline.scan_site.write_site``: two
weld-neck flanges on pipe necks, a floor and boxes, seen from one scanner) and runs its
spec as a user does, ``assemble run spool.toml -o out`` in a process of its own: the
flanges fitted into the scan, the spool solved between them. The same spec with the
flanges fixed at their true poses gives the truth (``true_cuts``): of the travel piece
(rounded to the millimetre), its solved length; of the other pieces, their values with
the travel cut as the scanned run cut it (what they must be, that piece cut). Printed
per seed: the status, the command's wall time, the flange faces' errors, and per free
parameter the error of its value in the cut list (the travel's solved length) and its
±; then the medians and the coverage: the share of parameters whose truth lies within
its ±.
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from assembly.fitting.sites import face_error
from assembly.pipeline.scan_site import cut_values, true_cuts, write_site


def trial(folder: Path, seed: int, noise: float, outliers: float) -> dict:
    """One seed's site, run by the command on the scan, and by the API on the truth."""
    spec, site = write_site(folder, seed, noise, outliers)
    began = time.perf_counter()
    command = [sys.executable, "-m", "assembly.cli", "run", str(spec), "-o", str(folder / "out")]
    subprocess.run(command, capture_output=True, check=False)
    seconds = time.perf_counter() - began
    scanned = json.loads((folder / "out" / "report.json").read_text())
    true = true_cuts(folder, site, seed, scanned)
    faces = [
        face_error(fit["world_from_part"], centre, normal)
        for fit, centre, normal in zip(scanned["fits"], site.centres, site.normals, strict=True)
    ]
    entries = {e["parameter"]: e for e in scanned["parameters"]["solved"]}
    errors = {
        name: (abs(value - true[name]), entries[name]["plus_minus"])
        for name, value in cut_values(scanned).items()
    }
    units = {name: " mm" if e["unit"] == "mm" else "°" for name, e in entries.items()}
    return {
        "status": scanned["status"],
        "seconds": seconds,
        "faces": faces,
        "errors": errors,
        "units": units,
    }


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
            unit = result["units"]
            cells = ", ".join(
                f"{name} {error:.3f}{unit[name]} ± {half:.3f}{unit[name]}"
                for name, (error, half) in result["errors"].items()
            )
            faces = ", ".join(f"{mm:.2f} mm {deg:.3f}°" for mm, deg in result["faces"])
            print(
                f"seed {seed}: {result['status']}, {result['seconds']:.1f} s; "
                f"faces {faces}; {cells}"
            )
    names, unit = list(trials[0]["errors"]), trials[0]["units"]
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
            f"{int(np.sum(error <= half)):>3d}/{len(error)}  ({unit[name].strip()})"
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
        f"{np.median([t['seconds'] for t in trials]):.1f} s a run of assemble run"
    )


if __name__ == "__main__":
    main()
