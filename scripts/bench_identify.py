"""Identification of partial noisy scans against a library with look-alikes.

    python scripts/bench_identify.py [--scans 3] [--distractors 50] [--large 100]

The library holds every shipped fitting and every real mesh (meshes/real),
plus ``--distractors`` variants of them: scaled by 0.8 or 1.25, or stretched along
their longest axis by 1.3 or 0.75 (the 250 mm straight beside the 100 and 500 mm ones
is a look-alike already). Each source gets ``--scans`` partial noisy scans (a slab of
20 to 40% cut away, noise of 0.2% of the diagonal, turned and moved, as points), each
identified by ``assembly.fitting.identify.identify``. Printed: the top-1 share, each wrong
answer (true -> found), the statuses, the runner-up of each scan with the winner's lead
(the confusion between look-alikes), and, against a library of ``--large`` parts, the
time of the first pass over it (once per process) and the cost of a scan over that of
its one right fit (median and largest).
"""

import argparse
import shutil
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from assembly.core.part import implicit_of, load_mesh  # noqa: E402
from assembly.fitting.fit import fit  # noqa: E402
from assembly.fitting.identify import described_part, identify  # noqa: E402
from scripts.bench_batch import partial_scan, sources  # noqa: E402

VARIANTS = (("scaled_0.8", 0.8, None), ("scaled_1.25", 1.25, None))
VARIANTS += (("stretched_1.3", None, 1.3), ("stretched_0.75", None, 0.75))


def variant(mesh, scale, stretch):
    out = mesh.copy()
    if scale is not None:
        out.apply_scale(scale)
    else:
        axis = int(np.argmax(np.ptp(out.vertices, axis=0)))
        matrix = np.eye(4)
        matrix[axis, axis] = stretch
        out.apply_transform(matrix)
    return out


def build_library(folder, distractors):
    """The sources copied and ``distractors`` variants written, as ``[(name, path)]``."""
    folder.mkdir()
    library = []
    for path in sources():
        target = folder / f"{path.stem}{path.suffix.lower()}"
        shutil.copy(path, target)
        library.append((path.stem, target))
    made = 0
    for name, scale, stretch in VARIANTS * 100:
        for path in sources():
            if made >= distractors:
                return library
            out = folder / f"{path.stem}_{name}_{made}.stl"
            variant(load_mesh(path), scale, stretch).export(out)
            library.append((out.stem, out))
            made += 1
    return library


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scans", type=int, default=3)
    parser.add_argument("--distractors", type=int, default=50)
    parser.add_argument("--large", type=int, default=100)
    parser.add_argument("--samples", type=int, default=1000)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        library = build_library(folder / "library", args.distractors)
        answers, statuses, runners = [], Counter(), {}
        total = len(sources()) * args.scans
        for path in sources():
            mesh = load_mesh(path)
            for _ in range(args.scans):
                found = identify(partial_scan(mesh, rng), library, k=3, samples=args.samples)
                named = [c["part"] for c in found["candidates"]]
                answers.append((path.stem, named[0] if named else None))
                print(
                    f"  scan {len(answers)} of {total}: {path.stem} -> {answers[-1][1]}, "
                    f"{found['seconds']:.1f} s",
                    file=sys.stderr,
                    flush=True,
                )
                statuses[found["status"]] += 1
                if len(named) > 1:
                    first, second = found["candidates"][:2]
                    runners.setdefault(path.stem, []).append(
                        (
                            second["part"],
                            first["inliers"] - second["inliers"],
                            first["coverage"] - second["coverage"],
                        )
                    )
        right = sum(truth == best for truth, best in answers)
        print(f"library: {len(library)} parts; scans: {len(answers)}")
        print(f"top-1: {right}/{len(answers)} = {right / len(answers):.1%}")
        print(f"statuses: {dict(statuses)}")
        for truth, best in answers:
            if truth != best:
                print(f"  wrong: {truth} -> {best}")
        print("runner-up of each scan (its part: the first's lead in inliers, in coverage):")
        for truth, seconds in runners.items():
            print(f"  {truth}: " + "; ".join(f"{p} ({a:+.2f}, {c:+.2f})" for p, a, c in seconds))
        large = build_library(folder / "large", args.large - len(sources()))
        began = time.perf_counter()
        for _, path in large:
            described_part(load_mesh(path))  # as a fresh process would, once
        print(
            f"first pass of {len(large)} parts, once per process: "
            f"{time.perf_counter() - began:.1f} s"
        )
        ratios = []
        for path in sources()[:: max(1, len(sources()) // 5)]:
            print(f"  against {len(large)} parts: {path.stem}", file=sys.stderr, flush=True)
            mesh = load_mesh(path)
            points = partial_scan(mesh, rng)
            implicit = implicit_of(mesh)  # built before: a worker keeps its trees
            began = time.perf_counter()
            fit(points, mesh, samples=args.samples, implicit=implicit, min_inliers=0.0)
            one = time.perf_counter() - began
            began = time.perf_counter()
            identify(points, large, samples=args.samples)
            ratios.append((time.perf_counter() - began) / one)
        print(
            f"cost of a scan against {len(large)} parts over one fit: median "
            f"{np.median(ratios):.2f}, largest {max(ratios):.2f} ({len(ratios)} scans)"
        )


if __name__ == "__main__":
    main()
