"""The paths of sd, cg and newton over the contours of the 2D Rosenbrock function.

    python scripts/rosenbrock.py [-o rosenbrock.png]

Residuals ``(10 (y - x^2), 1 - x)`` from (-1.2, 1); every method runs until the energy
is below 1e-22, so that its end lies within 1e-10 of (1, 1). Needs matplotlib
(``pip install -e ".[figures]"``).
"""

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from assembly.solvers import solve  # noqa: E402
from assembly.solvers.problems import rosenbrock  # noqa: E402

STYLE = {"sd": "tab:orange", "cg": "tab:green", "newton": "tab:red"}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", default="rosenbrock.png")
    args = parser.parse_args()
    x, y = np.meshgrid(np.linspace(-2.0, 2.0, 400), np.linspace(-1.0, 3.0, 400))
    energy = (10 * (y - x**2)) ** 2 + (1 - x) ** 2
    figure, axes = plt.subplots(figsize=(7, 6), dpi=120)
    axes.contour(x, y, energy, levels=np.logspace(-1, 3.5, 18), colors="0.7", linewidths=0.7)
    for method, colour in STYLE.items():
        result = solve(rosenbrock(), method, tolerance=1e-22, max_iterations=100_000)
        path = np.array([record.state for record in result.history])
        error = np.abs(result.state - 1.0).max()
        label = f"{method}: {result.iterations} iterations (|x - x*| = {error:.0e})"
        axes.plot(path[:, 0], path[:, 1], "-", color=colour, lw=1.2, label=label)
        axes.plot(path[:, 0], path[:, 1], ".", color=colour, ms=3)
        print(result.brief_report(), f"end {result.state}, max error {error:.1e}")
    axes.plot([-1.2], [1.0], "ks", label="start (-1.2, 1)")
    axes.plot([1.0], [1.0], "k*", ms=12, label="minimum (1, 1)")
    axes.set_xlabel("x")
    axes.set_ylabel("y")
    axes.set_title("Rosenbrock: 100 (y - x²)² + (1 - x)²")
    axes.legend(loc="lower right", fontsize=8)
    figure.tight_layout()
    figure.savefig(args.output)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
