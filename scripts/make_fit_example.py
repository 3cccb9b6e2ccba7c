"""The README's fit example: a partial, noisy, cluttered point-cloud scan of the fandisk.

    python scripts/make_fit_example.py [--seed 0] [-o fandisk_scan.ply]
    python scripts/make_fit_example.py --seeds 20      # the errors over 20 seeds

The scan holds 10,000 points of ``meshes/real/fandisk.obj``: the mesh with the
third of its surface beyond a random plane through it cut away, Gaussian noise of 0.2% of
its diagonal, 5% clutter (points uniform in the bounding box, grown by a tenth) and a
random rigid motion. ``-o`` writes the scan of ``--seed`` as a PLY point cloud and its
true pose (``world_from_part`` of the scan in the mesh's frame) beside it as
``<stem>.truth.json``; ``--seeds N`` fits the scans of seeds ``0..N-1`` by
``assemble fit`` (a subprocess each, as a user runs it) and prints each error, status
and wall time, and the median and spread of the rotation and translation errors.
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from assembly.core.part import load_mesh
from assembly.fitting.fit import pose_error

TARGET = Path(__file__).resolve().parents[1] / "meshes" / "real" / "fandisk.obj"
POINTS, NOISE, CLUTTER, CUT = 10_000, 0.002, 0.05, 1.0 / 3.0


def make_scan(mesh, seed):
    """``(points (n, 3) in the scan's frame, world_from_part (4, 4))`` of one seed."""
    rng = np.random.default_rng(seed)
    dense = mesh.sample(3 * POINTS, seed=rng)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    height = dense @ direction
    kept = dense[height <= np.quantile(height, 1.0 - CUT)]
    kept = kept[rng.choice(len(kept), int(POINTS * (1.0 - CLUTTER)), replace=False)]
    kept = kept + rng.normal(scale=NOISE * mesh.scale, size=kept.shape)
    low, high = mesh.bounds
    margin = 0.1 * (high - low)
    clutter = rng.uniform(low - margin, high + margin, size=(POINTS - len(kept), 3))
    points = rng.permutation(np.vstack([kept, clutter]))
    truth = np.eye(4)
    truth[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    truth[:3, 3] = rng.normal(size=3) * mesh.scale
    inverse = np.linalg.inv(truth)
    return points @ inverse[:3, :3].T + inverse[:3, 3], truth


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("-o", "--output", type=Path, default=Path("fandisk_scan.ply"))
    parser.add_argument("--seeds", type=int, default=0, help="fit this many seeds' scans")
    args = parser.parse_args()
    mesh = load_mesh(TARGET)
    if not args.seeds:
        points, truth = make_scan(mesh, args.seed)
        trimesh.PointCloud(points).export(args.output)
        truth_file = args.output.with_name(args.output.stem + ".truth.json")
        truth_file.write_text(json.dumps(truth.tolist()) + "\n")
        print(f"wrote {args.output} ({len(points)} points, seed {args.seed}) and {truth_file}")
        return
    rows = []
    print(f"{'seed':>4s} {'rot deg':>8s} {'trans/diag':>10s} {'status':>14s} {'wall s':>7s}")
    with tempfile.TemporaryDirectory() as work:
        for seed in range(args.seeds):
            points, truth = make_scan(mesh, seed)
            scan = Path(work) / "scan.ply"
            trimesh.PointCloud(points).export(scan)
            began = time.perf_counter()
            command = [sys.executable, "-m", "assembly", "fit", scan, TARGET, "-o", work]
            done = subprocess.run(command, capture_output=True, text=True, check=False)
            if done.returncode == 2:
                raise SystemExit(done.stderr)
            wall = time.perf_counter() - began
            report = json.loads((Path(work) / "report.json").read_text())
            pose = np.array(json.loads((Path(work) / "poses.json").read_text())["scan"])
            degrees, distance = pose_error(pose, truth)
            rows.append((degrees, distance / mesh.scale))
            print(
                f"{seed:4d} {degrees:8.4f} {distance / mesh.scale:10.2e} "
                f"{report['status']:>14s} {wall:7.2f}",
                flush=True,
            )
    errors = np.array(rows)
    for label, column in (("rotation (degrees)", 0), ("translation / diagonal", 1)):
        low, median, high = np.percentile(errors[:, column], [25, 50, 75])
        print(
            f"{label}: median {median:.3g}, quartiles {low:.3g} to {high:.3g}, "
            f"largest {errors[:, column].max():.3g} over {args.seeds} seeds"
        )
    print(f"noise: {NOISE:.3g} of the diagonal")


if __name__ == "__main__":
    main()
