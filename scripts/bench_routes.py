"""Routes from a blank layout and from random starts, through ``assemble run``.

    python scripts/bench_routes.py [--seeds 10] [--repeats 5]

For each shipped route (``meshes/closure.toml``, the NPS 4 closure demo, and
``meshes/rolling_offset.toml``, an NPS 6 rolling offset), written with no positions on
its route: the iterations, status and solve seconds of ``assemble run`` on the spec as
shipped (the parts placed from the mates); then the same spec with every free part given
a random position (in the box of the fixed parts' origins, 500 mm around) and a random
rotation (up to 180 degrees about a random axis), ``--seeds`` of them: how many converge,
how many reach the blank layout's route (every free angle within 0.01 degrees and every
free length within 0.1 mm), and their iterations (median and largest). Last, the median
of ``--repeats`` solves of each spec through the Python API (``run_spec``, nothing
written). Each CLI run is its own process; its wall time includes start-up.
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

from assembly.pipeline.run import run_spec

ROOT = Path(__file__).resolve().parents[1]
ROUTES = [ROOT / "meshes" / "closure.toml", ROOT / "meshes" / "rolling_offset.toml"]
SAME_ANGLE = 0.01  # degrees
SAME_LENGTH = 0.1  # mm


def run(spec: Path, folder: Path) -> tuple[dict, float]:
    """``(report, wall seconds)`` of ``assemble run spec -o folder``."""
    began = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "assembly.cli", "run", str(spec), "-o", str(folder)],
        cwd=ROOT,
        capture_output=True,
        check=False,
    )
    wall = time.perf_counter() - began
    return json.loads((folder / "report.json").read_text()), wall


def with_random_poses(text: str, seed: int, base: Path) -> str:
    """The spec's text with every free part given a random position and rotation, its
    mesh files named by their paths from ``base``, the spec's folder."""
    document = tomllib.loads(text)
    parts = document["parts"]
    for table in parts.values():
        if "mesh" in table:
            text = text.replace(f'mesh = "{table["mesh"]}"', f'mesh = "{base / table["mesh"]}"')
    fixed = [
        table.get("position", [0.0, 0.0, 0.0]) for table in parts.values() if table.get("fixed")
    ]
    low, high = np.min(fixed, axis=0) - 500.0, np.max(fixed, axis=0) + 500.0
    rng = np.random.default_rng(seed)
    for name, table in parts.items():
        if table.get("fixed"):
            continue
        position = rng.uniform(low, high).round(3).tolist()
        axis = rng.normal(size=3)
        rotation = (axis / np.linalg.norm(axis) * rng.uniform(0.0, 180.0)).round(3).tolist()
        text = text.replace(
            f"[parts.{name}]\n", f"[parts.{name}]\nposition = {position}\nrotation = {rotation}\n"
        )
    return text


def route(report: dict) -> dict[str, float]:
    """``{parameter: solved value}`` of a run's free parameters."""
    return {entry["parameter"]: entry["solved"] for entry in report["parameters"]["solved"]}


def same(a: dict[str, float], b: dict[str, float]) -> bool:
    """Whether two routes agree: angles within ``SAME_ANGLE``, lengths within ``SAME_LENGTH``."""
    return all(
        abs(a[name] - b[name]) <= (SAME_ANGLE if name.endswith(".angle") else SAME_LENGTH)
        for name in a
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(
        "| route | blank: status, iterations, solve s, wall s | random starts converged "
        "| same route | iterations, median (largest) | Python API solve s, median |"
    )
    print("|---|---|---|---|---|---|")
    for spec in ROUTES:
        with tempfile.TemporaryDirectory() as scratch:
            folder = Path(scratch)
            blank, wall = run(spec, folder / "blank")
            answer = route(blank)
            text = spec.read_text()
            converged, agreeing, counts = 0, 0, []
            for seed in range(args.seeds):
                started = folder / f"start_{seed}.toml"
                started.write_text(with_random_poses(text, seed, spec.parent))
                report, _ = run(started, folder / f"start_{seed}")
                if report["status"] == "converged":
                    converged += 1
                    counts.append(report["iterations"])
                    agreeing += same(route(report), answer)
        seconds = []
        for _ in range(args.repeats):
            began = time.perf_counter()
            run_spec(spec)
            seconds.append(time.perf_counter() - began)
        its = f"{int(np.median(counts))} ({max(counts)})" if counts else "-"
        print(
            f"| `{spec.name}` | {blank['status']}, {blank['iterations']}, "
            f"{blank['seconds']:.3f}, {wall:.2f} | {converged}/{args.seeds} "
            f"| {agreeing}/{args.seeds} | {its} | {np.median(seconds):.3f} |"
        )


if __name__ == "__main__":
    main()
