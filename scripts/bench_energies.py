"""Time residual plus sparse Jacobian of the two largest vectorized energies.

    python scripts/bench_energies.py [--repeats 5]

Rows: a `fit` term of 100,000 samples against a mesh of about 100,000 faces (the
fandisk of meshes/real, subdivided twice), and 10,000 port mates (a chain of 10,001
parts). Times are the median of the repeats of `Problem.evaluate`, which includes
stacking into one CSR matrix; the tree is built once, before timing, and its build time
is printed apart.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import trimesh

from assembly.core.part import Part
from assembly.core.problem import Problem
from energies.rotations import exp, matrix_from_pose
from energies.terms import Mate, PointOnSurface

REAL = Path(__file__).resolve().parents[1] / "meshes" / "real"


def target_mesh():
    path = REAL / "fandisk.obj"
    if not path.is_file():
        sys.exit(f"error: {path}: not found; the benchmark measures on it")
    mesh = trimesh.load(path, force="mesh")
    vertices, faces = trimesh.remesh.subdivide(mesh.vertices, mesh.faces)
    vertices, faces = trimesh.remesh.subdivide(vertices, faces)
    return "fandisk x16", trimesh.Trimesh(vertices, faces)


def median_seconds(function, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def fit_problem(samples):
    name, mesh = target_mesh()
    rng = np.random.default_rng(0)
    moved = matrix_from_pose(exp([0.02, -0.01, 0.03]), [0.01, 0.0, -0.02])
    target = Part("target", mesh, fixed=True)
    part = Part("part", mesh, world_from_part=moved)
    start = time.perf_counter()
    implicit = target.implicit
    build = time.perf_counter() - start
    points = mesh.sample(samples, seed=rng)
    problem = Problem([target, part])
    problem.add(PointOnSurface(points, implicit.implicit), ("part", "target"))
    return f"fit: {samples:,} samples on {name} ({len(mesh.faces):,} faces)", problem, build


def mate_problem(mates):
    box = trimesh.creation.box(extents=(0.2, 0.2, 1.0))
    rng = np.random.default_rng(1)
    parts = [
        Part(
            f"p{i}",
            box,
            fixed=i == 0,
            world_from_part=matrix_from_pose(exp(rng.normal(size=3) * 0.1), [0.0, 0.0, float(i)]),
        )
        for i in range(mates + 1)
    ]
    problem = Problem(parts)
    problem.add(
        Mate(*(np.tile(v, (mates, 1)) for v in ([0, 0, 0.5], [0, 0, 1], [0, 0, -0.5], [0, 0, -1]))),
        ([p.name for p in parts[:-1]], [p.name for p in parts[1:]]),
    )
    return f"mate: {mates:,} port mates, chain of {mates + 1:,} parts", problem, 0.0


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="one repeat: under a minute")
    args = parser.parse_args()
    if args.quick:
        args.repeats = 1
    print(f"{'case':58s} {'rows':>9s} {'nnz':>9s} {'tree s':>7s} {'eval s':>7s}")
    for label, problem, build in (fit_problem(100_000), mate_problem(10_000)):
        state = problem.initial_state()
        residual, jacobian = problem.evaluate(state)
        seconds = median_seconds(lambda p=problem, s=state: p.evaluate(s), args.repeats)
        print(f"{label:58s} {residual.size:9,d} {jacobian.nnz:9,d} {build:7.3f} {seconds:7.3f}")


if __name__ == "__main__":
    main()
