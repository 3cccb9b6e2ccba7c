"""The precision of a fit of a part onto an exact copy of itself, at every scale and
distance from the origin.

    python scripts/bench_fit_precision.py [--meshes featuretype.STL fandisk.obj]
        [--scales 1e-9 1e-6 1e-3 1 1e3 1e6 1e9] [--offsets 0 1 1e3 1e6] [--seeds 3]

Each mesh of ``meshes/real`` is scaled by each scale; the target is that mesh turned by
a random rotation and moved by the offset (in bounding-box diagonals of the scaled mesh)
along a random direction; the part is the scaled mesh in its own frame. ``fit`` (the
Python API, as ``assemble fit`` calls it) places the part onto the target. Printed per
scale and offset: the worst over the seeds of the rotation error (degrees) and of the
largest displacement of a part vertex from its true place (diagonals), with the statuses.
"""

import argparse
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from assembly.core.part import load_mesh
from assembly.fitting.fit import fit, pose_error

REAL = Path(__file__).resolve().parents[1] / "meshes" / "real"


def one(mesh, scale, offset, seed):
    """``(degrees, displacement in diagonals, status)`` of one fit."""
    rng = np.random.default_rng(seed)
    part = mesh.copy()
    part.apply_scale(scale)
    diagonal = float(np.linalg.norm(part.extents))
    truth = np.eye(4)
    truth[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    direction = rng.normal(size=3)
    truth[:3, 3] = offset * diagonal * direction / np.linalg.norm(direction)
    target = part.copy()
    target.apply_transform(truth)
    result = fit(part, target, seed=seed)
    degrees, _ = pose_error(result.world_from_part, truth)
    vertices = np.c_[part.vertices, np.ones(len(part.vertices))]
    moved = vertices @ (result.world_from_part - truth).T
    return degrees, float(np.abs(moved[:, :3]).max() / diagonal), str(result.status)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", nargs="+", default=["featuretype.STL", "fandisk.obj"])
    parser.add_argument(
        "--scales", type=float, nargs="+", default=[1e-9, 1e-6, 1e-3, 1, 1e3, 1e6, 1e9]
    )
    parser.add_argument("--offsets", type=float, nargs="+", default=[0, 1, 1e3, 1e6])
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    worst = (0.0, 0.0)
    for name in args.meshes:
        mesh = load_mesh(REAL / name)
        print(f"{name}: scale, offset (diagonals), worst rotation error (deg), worst")
        print("  displacement of a vertex (diagonals), statuses")
        for scale in args.scales:
            for offset in args.offsets:
                found = [one(mesh, scale, offset, seed) for seed in range(args.seeds)]
                degrees = max(f[0] for f in found)
                moved = max(f[1] for f in found)
                worst = (max(worst[0], degrees), max(worst[1], moved))
                statuses = ", ".join(sorted({f[2] for f in found}))
                print(
                    f"  {scale:7.0e} {offset:7.0e}  {degrees:9.2e}  {moved:9.2e}  {statuses}",
                    flush=True,
                )
    print(f"worst over the grid: {worst[0]:.2e} deg, {worst[1]:.2e} diagonals")


if __name__ == "__main__":
    main()
