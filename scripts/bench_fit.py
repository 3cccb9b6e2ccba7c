"""Mesh fitting against the ICP peers, on the real meshes of meshes/real.

    python scripts/bench_fit.py [--seeds 50] [--repeats 5] [--meshes fandisk.obj ...]

(``--seeds 0`` runs part one only, ``--sizes`` with no sizes part two only.)

Part one: for 1,000, 10,000 and 100,000 points sampled from the part moved by a
10 degree motion, with Gaussian noise of 0.1% of the diagonal, the rotation error
(degrees), translation error, RMS distance to the true surface and seconds of this
project's ``fit`` and of the peers that are installed: Open3D point-to-plane and
point-to-point ICP (target: 200,000 points with normals sampled from the target
mesh) and ``trimesh.registration.icp`` (reflection and scale off). Each row is the
median over ``--repeats`` seeds (a method whose first run takes longer than
``--budget`` seconds runs once), with the root mean square of the rotation errors
beside it; below the methods, the root mean square error expected of least squares on
the exact tangent planes at the true correspondences (``oracle tangent planes``: the
Cramer-Rao bound where only normal offsets carry information; at sharp edges exact
distances carry a little more), and the mean difference of the rotation errors of
``fit`` and Open3D point-to-plane on the same seeds. ``fit``
runs twice: with its default loss (truncated least squares, which ignores residuals
beyond 3.5 robust deviations), and as plain least squares (``loss=None``), which is
what the ICP peers minimize. Part two: the share of seeds in which each method lands
in the right pose (rotation error below 1 degree) from random motions of 30, 60 and 90
degrees, on 2,000 points.

Open3D is optional (``pip install open3d``; on Debian it needs ``libusb-1.0-0``);
trimesh's ICP needs ``rtree`` (``pip install -e ".[bench]"``), and is left out without it.
"""

import argparse
import time
from pathlib import Path

import numpy as np
import trimesh

from assembly.core.part import load_mesh
from assembly.fitting.fit import fit, pose_error
from energies.implicit import MeshImplicit
from energies.rotations import exp, matrix_from_pose

REAL = Path(__file__).resolve().parents[1] / "meshes" / "real"
MESHES = ["fandisk.obj", "featuretype.STL", "idler_riser.STL", "bunny.ply"]

try:
    import open3d
except ImportError:  # optional benchmark dependency
    open3d = None
try:
    import rtree  # trimesh's icp needs it: pip install -e ".[bench]"
except ImportError:
    rtree = None


def motion(rng, degrees, size):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    return matrix_from_pose(exp(axis * np.radians(degrees)), rng.normal(size=3) * 0.05 * size)


def scan(target, truth, count, noise, rng):
    """``count`` noisy points of the target surface, in the part frame ``truth^-1``, and
    the points before the noise with their normals, in the target frame."""
    exact, faces = target.sample(count, return_index=True, seed=rng)
    points = exact + rng.normal(size=(count, 3)) * noise
    inverse = np.linalg.inv(truth)
    moved = points @ inverse[:3, :3].T + inverse[:3, 3]
    return moved, exact, target.face_normals[faces]


def rotation_bound(points, normals, noise):
    """Expected RMS rotation error (degrees) of least squares on exact tangent planes.

    Isotropic Gaussian noise of deviation ``noise`` on points ``(m, 3)`` of a surface
    with unit normals ``(m, 3)``, matched to their true tangent planes: a sample's
    residual is its normal offset, with the Jacobian ``[n, x x n]`` in (translation,
    rotation), and the rotation's covariance is the rotation block of
    ``noise^2 (J^T J)^-1``, the Cramer-Rao bound of that linear model.
    """
    jacobian = np.hstack([normals, np.cross(points, normals)])
    covariance = np.linalg.inv(jacobian.T @ jacobian) * noise**2
    return float(np.degrees(np.sqrt(np.trace(covariance[3:, 3:]))))


class Peers:
    """The ICP methods, each ``(name, function(points) -> (pose, seconds))``."""

    def __init__(self, target, implicit):
        self.target = target
        self.implicit = implicit
        self.methods = [("project fit", self.project), ("project least squares", self.squares)]
        if open3d is not None:
            dense, faces = trimesh.sample.sample_surface(target, 200_000, seed=0)
            cloud = open3d.geometry.PointCloud(open3d.utility.Vector3dVector(dense))
            cloud.normals = open3d.utility.Vector3dVector(target.face_normals[faces])
            self.cloud = cloud
            self.methods += [
                ("open3d point-to-plane", self.open3d_plane),
                ("open3d point-to-point", self.open3d_point),
            ]
        if rtree is not None:
            self.methods.append(("trimesh icp", self.trimesh_icp))

    def project(self, points, loss="truncated"):
        start = time.perf_counter()
        result = fit(points, self.target, implicit=self.implicit, loss=loss)
        return result.world_from_part, time.perf_counter() - start

    def squares(self, points):
        return self.project(points, loss=None)

    def _open3d(self, points, estimation):
        start = time.perf_counter()
        source = open3d.geometry.PointCloud(open3d.utility.Vector3dVector(points))
        reach = 0.1 * self.target.scale
        criteria = open3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=100)
        result = open3d.pipelines.registration.registration_icp(
            source, self.cloud, reach, np.eye(4), estimation, criteria
        )
        return np.asarray(result.transformation), time.perf_counter() - start

    def open3d_plane(self, points):
        return self._open3d(
            points, open3d.pipelines.registration.TransformationEstimationPointToPlane()
        )

    def open3d_point(self, points):
        return self._open3d(
            points, open3d.pipelines.registration.TransformationEstimationPointToPoint()
        )

    def trimesh_icp(self, points):
        start = time.perf_counter()
        matrix, _, _ = trimesh.registration.icp(
            points, self.target, initial=np.eye(4), max_iterations=50, reflection=False, scale=False
        )
        return matrix, time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--meshes", nargs="+", default=MESHES)
    parser.add_argument("--sizes", type=int, nargs="*", default=[1_000, 10_000, 100_000])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--budget", type=float, default=20.0)
    parser.add_argument(
        "--quick",
        action="store_true",
        help="fandisk only, 1,000 points, 2 repeats, 2 seeds: under a minute",
    )
    args = parser.parse_args()
    if args.quick:
        args.meshes, args.sizes, args.repeats, args.seeds = ["fandisk.obj"], [1_000], 2, 2
    print(f"part one: 10 degree motion, noise 0.1% of the diagonal, median of {args.repeats} seeds")
    print(
        f"{'mesh':16s} {'points':>7s} {'method':22s} {'rot deg':>9s} {'rot rms':>9s} "
        f"{'trans/diag':>10s} {'rms/diag':>9s} {'seconds':>8s} {'runs':>5s}"
    )
    peers = {}
    for name in args.meshes:
        target = load_mesh(REAL / name)
        implicit = MeshImplicit(target)
        peers[name] = Peers(target, implicit)
    for name in args.meshes if args.sizes else []:
        target, implicit = peers[name].target, peers[name].implicit
        for count in args.sizes:
            rows = {method: [] for method, _ in peers[name].methods}
            bounds = []
            for repeat in range(args.repeats):
                rng = np.random.default_rng(count + repeat)
                truth = motion(rng, 10.0, target.scale)
                noise = 0.001 * target.scale
                points, exact, normals = scan(target, truth, count, noise, rng)
                bounds.append(rotation_bound(exact, normals, noise))
                for method, run in peers[name].methods:
                    if rows[method] and rows[method][0][3] > args.budget:
                        continue
                    pose, seconds = run(points)
                    rotation, translation = pose_error(pose, truth)
                    moved = points @ pose[:3, :3].T + pose[:3, 3]
                    rms = float(np.sqrt(np.mean(implicit.implicit(moved)[0] ** 2)))
                    rows[method].append((rotation, translation, rms, seconds))
            for method, measured in rows.items():
                rotation, translation, rms, seconds = np.median(measured, axis=0)
                rotation_rms = np.sqrt(np.mean(np.square(measured)[:, 0]))
                print(
                    f"{name:16s} {count:7d} {method:22s} {rotation:9.4f} {rotation_rms:9.4f} "
                    f"{translation / target.scale:10.2e} {rms / target.scale:9.2e} "
                    f"{seconds:8.3f} {len(measured):5d}",
                    flush=True,
                )
            bound = np.sqrt(np.mean(np.square(bounds)))
            print(f"{name:16s} {count:7d} {'oracle tangent planes':22s} {'':9s} {bound:9.4f}")
            ours, theirs = rows["project fit"], rows.get("open3d point-to-plane", [])
            if len(theirs) == len(ours) > 1:
                difference = np.array(ours)[:, 0] - np.array(theirs)[:, 0]
                spread = 2.0 * difference.std(ddof=1) / np.sqrt(len(difference))
                print(
                    f"{name:16s} {count:7d} fit - open3d plane, rotation: "
                    f"{difference.mean():+.5f} +- {spread:.5f} degrees (mean, 2 standard errors)"
                )
    if not args.seeds:
        return
    print(f"\npart two: share of {args.seeds} seeds in the right pose (rotation error < 1 degree)")

    def global_methods(name):  # least squares is the same search: one fit row is enough
        return [(m, run) for m, run in peers[name].methods if m != "project least squares"]

    print(
        f"{'mesh':16s} {'degrees':>7s} "
        + " ".join(f"{m:>22s}" for m, _ in global_methods(args.meshes[0]))
    )
    for name in args.meshes:
        target = peers[name].target
        methods = global_methods(name)
        for degrees in (30, 60, 90):
            wins = np.zeros(len(methods))
            for seed in range(args.seeds):
                rng = np.random.default_rng(1000 * degrees + seed)
                truth = motion(rng, degrees, target.scale)
                points = scan(target, truth, 2000, 0.001 * target.scale, rng)[0]
                for k, (_, run) in enumerate(methods):
                    wins[k] += pose_error(run(points)[0], truth)[0] < 1.0
            print(
                f"{name:16s} {degrees:7d} " + " ".join(f"{w / args.seeds:22.0%}" for w in wins),
                flush=True,
            )


if __name__ == "__main__":
    main()
