"""Closed loops of hard mates: how often each method closes them, and how fast.

    python scripts/bench_hard_loops.py [--seeds 20]

The loop is ``examples.rectangular_loop``: four straight pipes and four elbows, the first
pipe fixed, every other part started off by a random turn (half to all of the start's
degrees) and a random shift (half to all of its length, the loop being 2 by 1). Every
mate is hard for ``sqp`` and ``nlopt:LD_SLSQP`` and soft for ``newton``, with or without
``twist``, from a mild start (12 degrees, 0.25) and a rough one (25 degrees, 0.4). For
each: how many of ``--seeds`` converge to a violation of at most 1e-10 (an energy of at
most 1e-12 for the soft mates), the median and largest iterations of those that do, and
the median seconds of a solve. Through the Python API, in this process.
"""

import argparse
import time

import numpy as np

from assembly.core import examples
from assembly.solvers import Termination, solve

METHODS = ["sqp", "nlopt:LD_SLSQP", "newton"]
STARTS = [(12.0, 0.25), (25.0, 0.4)]


def run(method: str, twist: bool, degrees: float, length: float, seed: int):
    """``(converged, iterations, seconds)`` of one loop."""
    problem, _ = examples.rectangular_loop(
        perturb_deg=degrees, perturb_length=length, seed=seed, twist=twist
    )
    hard = method != "newton"
    for binding in problem.bindings:
        binding.hard = hard
    began = time.perf_counter()
    result = solve(problem, method, max_iterations=300, constraint_tolerance=1e-10, tolerance=1e-12)
    seconds = time.perf_counter() - began
    return result.termination is Termination.CONVERGED, result.iterations, seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    args = parser.parse_args()
    print(f"{'method':16} {'twist':6} {'start':10} {'closed':>7} {'its':>5} {'max':>4} {'s':>7}")
    for method in METHODS:
        for twist in (False, True):
            for degrees, length in STARTS:
                runs = [run(method, twist, degrees, length, s) for s in range(args.seeds)]
                iterations = [its for ok, its, _ in runs if ok]
                seconds = float(np.median([s for _, _, s in runs]))
                median = f"{np.median(iterations):5.0f}" if iterations else "    -"
                largest = f"{max(iterations):4d}" if iterations else "   -"
                print(
                    f"{method:16} {'yes' if twist else 'no':6} {f'{degrees:g}°/{length:g}':10} "
                    f"{len(iterations):3d}/{args.seeds:<3d} {median} {largest} {seconds:7.3f}"
                )


if __name__ == "__main__":
    main()
