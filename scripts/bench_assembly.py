"""Iterations and seconds of every method on chains and closed rings of N mated parts.

    python scripts/bench_assembly.py [--sizes 10 100 1000 2000] [--budget 60]

Problems (``assembly.core.examples``): a chain of N straight pipes, the first fixed, and a
closed ring of N wedges; each free part starts up to 12 degrees and 0.25 length units
away from its place, every mate holds origins, axes and twist. Beside the project's
methods, ``scipy.optimize.least_squares`` (method ``trf``) minimizes the same residuals
in the same chart with the project's own sparse Jacobian, stopped by a callback as
soon as its energy is below the same tolerance. A run is stopped after ``--budget``
seconds (its energy then shows how far it got), and a method stopped so is not run at
the larger sizes.
"""

import argparse
import time

import numpy as np
from scipy.optimize import least_squares

from assembly.core import examples
from assembly.solvers import solve

METHODS = ["newton", "sqp", "cg", "sd", "nlopt:LD_LBFGS", "nlopt:LD_SLSQP", "scipy:trf"]
DENSE = {"nlopt:LD_SLSQP": 1500}  # dense methods: largest number of unknowns to try


def run_scipy(problem, tolerance, budget):
    start = problem.initial_state()

    def residual(x):
        return problem.residual(problem.retract(start, x))

    def jacobian(x):
        return problem.jacobian(problem.retract(start, x)) @ problem.retraction_jacobian(x)

    def stop_at_tolerance(intermediate_result):
        if 2.0 * intermediate_result.cost <= tolerance or time.perf_counter() - began > budget:
            raise StopIteration

    began = time.perf_counter()
    out = least_squares(
        residual,
        np.zeros(problem.size),
        jac=jacobian,
        method="trf",
        ftol=1e-15,
        xtol=1e-15,
        gtol=1e-15,
        max_nfev=1000,
        callback=stop_at_tolerance,
    )
    seconds = time.perf_counter() - began
    energy = float(out.fun @ out.fun)
    return out.njev, out.nfev, seconds, energy


def run_method(method, problem, tolerance, budget):
    """``(iterations, evaluations, seconds, energy)`` of one run, stopped after ``budget`` s."""
    if method == "scipy:trf":
        return run_scipy(problem, tolerance, budget)
    began = time.perf_counter()
    result = solve(
        problem,
        method,
        tolerance=tolerance,
        max_iterations=100_000,
        callback=lambda record: time.perf_counter() - began > budget,
    )
    return result.iterations, result.evaluations, result.seconds, result.energy


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000, 2000])
    parser.add_argument("--budget", type=float, default=60.0)
    parser.add_argument("--tolerance", type=float, default=1e-10)
    parser.add_argument(
        "--quick", action="store_true", help="sizes 10 and 50, a 3 s budget: under a minute"
    )
    args = parser.parse_args()
    if args.quick:
        args.sizes, args.budget = [10, 50], 3.0
    print(f"energy tolerance {args.tolerance:g}; seconds are wall time of the solve only")
    print(
        f"{'problem':8s} {'N':>5s} {'method':16s} {'iters':>6s} {'evals':>6s} "
        f"{'seconds':>9s} {'energy':>10s}"
    )
    for name, build in (("chain", examples.chain), ("ring", examples.ring)):
        slow = {}
        for n in args.sizes:
            for method in METHODS:
                problem, _ = build(n, twist=True, seed=1)
                if method in slow:
                    print(f"{name:8s} {n:5d} {method:16s} {'skipped: ' + slow[method]:>34s}")
                    continue
                if problem.size > DENSE.get(method, np.inf):
                    print(f"{name:8s} {n:5d} {method:16s} {'skipped: dense':>34s}")
                    continue
                iterations, evaluations, seconds, energy = run_method(
                    method, problem, args.tolerance, args.budget
                )
                print(
                    f"{name:8s} {n:5d} {method:16s} {iterations:6d} {evaluations:6d} "
                    f"{seconds:9.3f} {energy:10.2e}",
                    flush=True,
                )
                if seconds > args.budget or energy > args.tolerance:
                    slow[method] = f"{energy:.0e} after {seconds:.0f} s at N={n}"


if __name__ == "__main__":
    main()
