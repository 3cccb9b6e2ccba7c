"""A flange found in a cluttered, partial site scan: how far off its face lands.

    python scripts/bench_site_fit.py [--seeds 10] [--noise 0.5] [--outliers 0.15]
        [--radius 200]

Each seed writes a synthetic site (``assembly.fitting.sites.site_scan``: two weld-neck
flanges on pipe necks, a floor, four boxes, seen from one scanner, with Gaussian noise
and a share of outliers over the scene's box). For each flange the scan is cut to a
sphere of ``--radius`` mm about a point 20 mm (deviation) from its face centre, as a
point picked in a viewer, and the flange is fitted into it two ways:

- ``part -> scan``: ``fit(flange, region)``, what ``assemble fit flange.stl region.npy``
  does: the search drives the flange's samples onto the scan, and the last refinement
  the scan's points near it onto the flange (``assembly.fitting.seen``);
- ``scan -> part``: ``fit(region, flange)``: the scan's points driven onto the flange
  from the start.

Printed: per way, the median and worst over flanges and seeds of the face centre's
distance from the truth (mm) and of the angle between the face normals (degrees).
"""

import argparse

import numpy as np
import trimesh

from assembly.fitting.fit import fit
from assembly.fitting.sites import FLANGE, face_error, site_scan

WAYS = ("part -> scan", "scan -> part")


def poses(flange, region):
    """The flange's ``world_from_part`` by each of ``WAYS``."""
    return fit(flange, region).world_from_part, np.linalg.inv(fit(region, flange).world_from_part)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--noise", type=float, default=0.5)
    parser.add_argument("--outliers", type=float, default=0.15)
    parser.add_argument("--radius", type=float, default=200.0)
    args = parser.parse_args()
    flange = trimesh.load(FLANGE, force="mesh")
    errors = {way: [] for way in WAYS}
    for seed in range(args.seeds):
        site = site_scan(seed, args.noise, args.outliers)
        rng = np.random.default_rng(seed)
        for centre, normal in zip(site.centres, site.normals, strict=True):
            near = centre + rng.normal(scale=20.0, size=3)
            region = site.points[np.linalg.norm(site.points - near, axis=1) <= args.radius]
            for way, pose in zip(WAYS, poses(flange, region), strict=True):
                errors[way].append(face_error(pose, centre, normal))
        print(f"  seed {seed}: {len(site.points)} points", flush=True)
    print(
        f"{'way':>14s} {'median mm':>10s} {'worst mm':>9s} {'median deg':>11s} {'worst deg':>10s}"
    )
    for way in WAYS:
        mm, deg = np.array(errors[way]).T
        print(
            f"{way:>14s} {np.median(mm):10.2f} {mm.max():9.2f} "
            f"{np.median(deg):11.3f} {deg.max():10.3f}"
        )


if __name__ == "__main__":
    main()
