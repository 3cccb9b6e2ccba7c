"""Start-up of the command line: wall time of the light commands, and what each loads.

    python scripts/bench_startup.py [--runs 3]

Each command runs ``--runs`` times as its own process (``python -m assembly.cli``, as
``assemble`` does) after one warm-up; printed are the median, smallest and largest wall
time, then, from one more run under ``python -X importtime``, the libraries it
imported and the time spent importing each: the sum of the own ("self") times of its
modules, so that a library imported from within another counts as itself; last, the
time of a process that only imports numpy, scipy.sparse and trimesh, the floor of
``check``.
"""

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = (["--version"], ["--help"], ["check", "meshes/demo.toml"])
SHOWN = 0.005  # seconds: a library whose import took less is not named


FLOOR = "import numpy, scipy.sparse, trimesh"  # what check cannot do without


def run(argv, extra=(), command=None):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    command = command or [sys.executable, *extra, "-m", "assembly.cli", *argv]
    began = time.perf_counter()
    done = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"error: {' '.join(argv)}: exit status {done.returncode}: {done.stderr.strip()}")
    return time.perf_counter() - began, done.stderr


def loaded(stderr):
    """``{top package: seconds}`` of an ``-X importtime`` log, largest first."""
    out = {}
    for line in stderr.splitlines():
        if not line.startswith("import time:") or "self" in line:
            continue
        own, _, name = line.removeprefix("import time:").split("|")
        top = name.strip().split(".")[0].lstrip("_")
        out[top] = out.get(top, 0.0) + int(own) / 1e6
    return dict(sorted(((k, v) for k, v in out.items() if v >= SHOWN), key=lambda kv: -kv[1]))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    for argv in COMMANDS:
        run(argv)
        times = [run(argv)[0] for _ in range(args.runs)]
        libraries = loaded(run(argv, ("-X", "importtime"))[1])
        print(
            f"assemble {' '.join(argv)}: median {statistics.median(times):.2f} s "
            f"(min {min(times):.2f}, max {max(times):.2f}, {args.runs} runs); loads "
            + (", ".join(f"{k} {v:.2f} s" for k, v in libraries.items()) or "no library")
        )
    floor = [sys.executable, "-c", FLOOR]
    run([], command=floor)
    times = [run([], command=floor)[0] for _ in range(args.runs)]
    print(f"python -c '{FLOOR}': median {statistics.median(times):.2f} s ({args.runs} runs)")


if __name__ == "__main__":
    main()
