"""Fuzz ``assemble`` with mutated specs and fit inputs, each in a subprocess.

    python scripts/fuzz.py [--specs 10000] [--fits 1000] [--seed 0] [--limit 30]

Specs are mutations of the three-piece chain (``run``, after ``check``) and of the
README's flight around a sphere (``spacetime``), half each (``tests/assembly/fuzzing.py``:
hostile values, dropped keys, entries repeated up to 500 times, added keys). Fit inputs
are shipped meshes made hostile: a NaN, huge or collapsed vertex, all faces flat, the
scale or offset taken to 1e-9 or 1e9, or hostile ``--samples``. Each run must keep the
property of ``fuzzing.outcome`` within ``--limit`` seconds. Printed: the counts by
outcome, and each run that broke the property with its reason, input kept under
``--keep``.
"""

import argparse
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np
import trimesh
from hypothesis import HealthCheck, Phase, given, seed, settings

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.assembly.cli_helpers import assemble  # noqa: E402
from tests.assembly.fuzzing import mutated, outcome, sources, written  # noqa: E402

MESHES = ROOT / "meshes"


def assemble_within(argv, cwd, limit):
    """``(exit status, stderr)`` of a CLI run, the status ``None`` past ``limit`` s."""
    try:
        status, _, err = assemble(*argv, cwd=cwd, timeout=limit)
    except subprocess.TimeoutExpired:
        return None, ""
    return status, err


def hostile_mesh(rng, folder):
    """A shipped mesh made hostile, written as OBJ; the command's extra arguments."""
    mesh = trimesh.load(MESHES / rng.choice(["cap.stl", "elbow_45.stl", "tee_equal.stl"]))
    vertices = np.array(mesh.vertices)
    kind = rng.choice(["nan", "huge", "collapsed", "flat", "scale", "offset", "samples"])
    extra = []
    if kind == "nan":
        vertices[rng.integers(len(vertices))] = np.nan
    elif kind == "huge":
        vertices[rng.integers(len(vertices))] = 1e300
    elif kind == "collapsed":
        vertices[:] = vertices[0]
    elif kind == "flat":
        vertices[:, 2] = 0.0
        vertices[:, 1] = 0.0
    elif kind == "scale":
        vertices *= rng.choice([1e-9, 1e-6, 1e3, 1e9])
    elif kind == "offset":
        vertices += rng.choice([1e6, 1e9, 1e16]) * mesh.scale
    else:
        extra = ["--samples", str(rng.choice([0, -5, 3, 99999999999, 1_000_001]))]
    path = folder / "part.obj"
    trimesh.Trimesh(vertices, mesh.faces, process=False).export(path)
    return path, kind, extra


def check_runs(runs, label, folder, limit, counts, broken, keep):
    """Run each argv of ``runs`` in ``folder``; count its outcome under ``label``, or
    keep its inputs and the reason where it broke the property."""
    for argv in runs:
        status, err = assemble_within(argv, folder, limit)
        try:
            if status is None:
                raise AssertionError(f"ran past {limit:.0f} s")
            if argv[0] == "check":
                assert status in (0, 1, 2) and "Traceback" not in err, err
                kind = "checked"
            else:
                kind = outcome(status, err, folder / "out")
            counts[f"{label}: {kind}"] += 1
        except AssertionError as error:
            counts[f"{label}: BROKEN"] += 1
            kept = keep / f"{len(broken):05d}"
            kept.mkdir(parents=True, exist_ok=True)
            for path in folder.iterdir():
                if path.is_file():
                    shutil.copy(path, kept / path.name)
            broken.append((kept, argv[0], (str(error).splitlines() or [""])[0][:200]))
            return


def emptied(folder):
    for path in folder.iterdir():
        shutil.rmtree(path) if path.is_dir() else path.unlink()
    return folder


def fuzz_specs(command, document, folder, args, counts, broken):
    """``args.specs // 2`` mutations of ``document`` through ``command`` (and ``check``)."""

    @seed(args.seed)
    @settings(
        max_examples=args.specs // 2,
        database=None,
        deadline=None,
        phases=[Phase.generate],
        suppress_health_check=list(HealthCheck),
    )
    @given(mutant=mutated(document))
    def one(mutant):
        spec = written(mutant, emptied(folder))
        if spec is None:
            counts["not writable as TOML"] += 1
            return
        runs = [["check", spec]] if command == "run" else []
        runs.append([command, spec, "-o", folder / "out"])
        check_runs(runs, f"{command} spec", folder, args.limit, counts, broken, args.keep)
        done = sum(counts.values())
        if done % 100 == 0:
            print(f"{done} runs: {dict(counts)}", file=sys.stderr, flush=True)

    one()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--specs", type=int, default=10_000)
    parser.add_argument("--fits", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--limit", type=float, default=30.0)
    parser.add_argument("--keep", type=Path, default=Path("fuzz-failures"))
    args = parser.parse_args()
    counts, broken = Counter(), []
    documents = sources()
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        for command in ("run", "spacetime"):
            fuzz_specs(command, documents[command], folder, args, counts, broken)
        rng = np.random.default_rng(args.seed)
        for _ in range(args.fits):
            part, kind, extra = hostile_mesh(rng, emptied(folder))
            runs = [["fit", part, MESHES / "cap.stl", "-o", folder / "out", *extra]]
            check_runs(runs, f"fit ({kind})", folder, args.limit, counts, broken, args.keep)
    for label, count in sorted(counts.items()):
        print(f"{count:6d}  {label}")
    for kept, command, reason in broken:
        print(f"broken {kept} {command}: {reason}")
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
