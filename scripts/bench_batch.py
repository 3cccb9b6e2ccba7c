"""A batch of fit jobs, serially and on a Dask LocalCluster: throughput and overhead.

    python scripts/bench_batch.py [--jobs 200] [--workers 2] [--samples 1000]

Scans are made from the shipped fittings and the real meshes (meshes/real):
a slab of 20 to 40% cut away, noise of 0.2% of the diagonal, turned and moved, saved as
point clouds (``.npy``). Each job fits a scan onto its part (``assemble fit``). The same
manifest runs twice: serially (each job through ``assembly.pipeline.batch.run_job`` in this
process, one after another) and with ``assemble batch``'s LocalCluster of ``--workers``
processes, a fresh output folder each. Printed: both wall times, the throughput ratio,
the jobs' own seconds, and the per-job overhead of the batch (its wall time times the
workers, less the jobs' own seconds, over the jobs), the jobs that failed with an
error (a fit that ends ``not_converged`` or ``poor_fit`` is a job done), and whether
every job's status is the same both ways.
"""

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from assembly.core.part import load_mesh  # noqa: E402
from assembly.pipeline.batch import read_manifest, run_batch, run_job  # noqa: E402

REAL = ROOT / "meshes" / "real"
SHIPPED = ("pipe_straight_100", "pipe_straight_250", "pipe_straight_500", "elbow_90")
SHIPPED += ("elbow_45", "tee_equal", "reducer_concentric", "flange_weld_neck", "cap")


REAL_MESHES = ("bunny.ply", "fandisk.obj", "featuretype.STL", "idler_riser.STL", "nut.ply")


def sources():
    """The meshes scans are made of: the shipped fittings and the real meshes; exits with
    a line naming the first one missing, rather than measuring fewer."""
    out = [ROOT / "meshes" / f"{stem}.stl" for stem in SHIPPED]
    out += [REAL / name for name in REAL_MESHES]
    missing = [path for path in out if not path.is_file()]
    if missing:
        sys.exit(f"error: {missing[0]}: not found; the benchmark needs every source mesh")
    return out


def partial_scan(mesh, rng):
    """A partial noisy scan of a mesh as points ``(m, 3)``: 4,000 surface samples, a
    slab of 20 to 40% of them cut away, turned and moved, noise of 0.2% of the diagonal."""
    points, _ = trimesh.sample.sample_surface(mesh, 4000, seed=int(rng.integers(1 << 30)))
    axis = rng.normal(size=3)
    heights = points @ (axis / np.linalg.norm(axis))
    points = points[heights > np.quantile(heights, rng.uniform(0.2, 0.4))]
    turn = trimesh.transformations.random_rotation_matrix(rng.random(3))[:3, :3]
    points = points @ turn.T + rng.normal(scale=mesh.scale, size=3)
    return points + rng.normal(scale=0.002 * mesh.scale, size=points.shape)


def make_scans(folder, count, seed=0):
    """``count`` scans of the sources in turn, and the manifest of their fits."""
    rng = np.random.default_rng(seed)
    meshes = [(path, load_mesh(path)) for path in sources()]
    lines = []
    for k in range(count):
        path, mesh = meshes[k % len(meshes)]
        scan = folder / f"scan_{k:03d}.npy"
        np.save(scan, partial_scan(mesh, rng))
        lines += ["[[jobs]]", f'name = "fit-{k:03d}"', 'command = "fit"']
        lines.append(f'args = ["{scan.name}", "{path}", "--samples", "SAMPLES"]')
    manifest = folder / "jobs.toml"
    manifest.write_text("\n".join(lines) + "\n")
    return manifest


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=200)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--samples", type=int, default=1000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        manifest = make_scans(folder, args.jobs)
        manifest.write_text(manifest.read_text().replace("SAMPLES", str(args.samples)))
        jobs = read_manifest(manifest)
        began = time.perf_counter()
        serial = [run_job(job, str(folder), str(folder / "serial")) for job in jobs]
        serial_wall = time.perf_counter() - began
        began = time.perf_counter()
        batch = run_batch(manifest, folder / "batch", workers=args.workers)
        batch_wall = time.perf_counter() - began
        own = sum(r["seconds"] for r in batch)
        failed = [r for r in serial + batch if r["status"] == "error"]
        same = {r["job"]: r["status"] for r in serial} == {r["job"]: r["status"] for r in batch}
    print(
        json.dumps(
            {
                "jobs": args.jobs,
                "workers": args.workers,
                "serial_seconds": serial_wall,
                "batch_seconds": batch_wall,
                "throughput_ratio": serial_wall / batch_wall,
                "jobs_own_seconds": own,
                "overhead_per_job": (batch_wall * args.workers - own) / args.jobs,
                "failed": len(failed),
                "same_statuses": same,
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
