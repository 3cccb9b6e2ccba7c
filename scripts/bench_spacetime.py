"""Spacetime rest-to-rest flights: this module against dense SQP and IPOPT.

    python scripts/bench_spacetime.py [--sizes 50 200 1000 5000 20000 100000] [--budget 60]
    python scripts/bench_spacetime.py --obstacles [--sizes 101 401 1601 10001] [--runs 3]
    python scripts/bench_spacetime.py --spheres 200 [--sizes 61] [--seeds 1 2 3]

With ``--obstacles``: the floor-and-sphere flight of ``meshes/flight_obstacles.toml``
at each size, through ``solve_best`` (the path the ``spacetime`` command takes), wall
seconds as the median of ``--runs``, the objective, and the iterations of every level
and start.

With ``--spheres N``: that flight with N random spheres (radius 0.03 to 0.15, centres in
the box 0.1..0.9 x -0.4..0.4 x 0..0.5, none over either end) in place of its sphere, one
spec file per seed, each through ``assemble spacetime`` in its own process: the status,
wall seconds, peak resident memory (the child's ``ru_maxrss``) and the lines on stdout.

m = 1, g = (0, 0, -9.81), from (0, 0, 0) to (1, 0, 0) in one second, at rest at both
ends. The exact discrete optimum is known in closed form: the x samples are a cubic in
the sample index (the fourth differences vanish) and the path stays at z = 0, so
``R = h sum a_i^2 + h (n - 2) g^2``. Rows: seconds (setup, and end to end) and the
objective's relative error, for this module, ``scipy.optimize.minimize(method="SLSQP")``
and nlopt LD_SLSQP (each until a run exceeds ``--budget`` seconds) and CasADi + IPOPT
where it is installed (``pip install casadi``, optional).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from assembly.dynamics.particle import Particle, solve
from assembly.dynamics.particle_spec import load_spacetime
from assembly.dynamics.search import solve_best

G = np.array([0.0, 0.0, -9.81])


def problem(n):
    return Particle(
        samples=n,
        gravity=tuple(G),
        positions=[(0.0, (0, 0, 0)), (1.0, (1, 0, 0))],
        velocities=[(0.0, (0, 0, 0)), (1.0, (0, 0, 0))],
    )


def exact(n):
    h = 1.0 / (n - 1)
    i = np.arange(n, dtype=float)
    # x_i = c0 + c1 i + c2 i^2 + c3 i^3 with x_0 = 0, x_1 = x_0, x_{n-1} = 1, x_{n-1} = x_{n-2}
    basis = lambda k: np.array([1.0, k, k * k, k**3])  # noqa: E731
    rows = np.array([basis(0), basis(1) - basis(0), basis(n - 1), basis(n - 1) - basis(n - 2)])
    c = np.linalg.solve(rows, [0.0, 0.0, 1.0, 0.0])
    x = np.stack([basis(k) for k in i]) @ c
    a = (x[2:] - 2 * x[1:-1] + x[:-2]) / h**2
    return h * np.sum(a**2) + h * (n - 2) * float(G @ G)


def dense_pieces(n):
    """Objective, equality constraints and their Jacobians over ``(x (3n), f (3(n-2)))``."""
    h = 1.0 / (n - 1)
    size = 3 * n + 3 * (n - 2)
    rows = []
    for i in range(1, n - 1):
        block = np.zeros((3, size))
        for offset, c in ((-1, 1.0), (0, -2.0), (1, 1.0)):
            block[:, 3 * (i + offset) : 3 * (i + offset) + 3] = c / h**2 * np.eye(3)
        block[:, 3 * n + 3 * (i - 1) : 3 * n + 3 * i] = -np.eye(3)
        rows.append(block)
    rhs = list(np.tile(G, n - 2))
    for k, value in ((0, 0.0), (n - 1, 1.0)):
        block = np.zeros((3, size))
        block[:, 3 * k : 3 * k + 3] = np.eye(3)
        rows.append(block)
        rhs += [value, 0.0, 0.0]
    for k in (1, n - 1):
        block = np.zeros((3, size))
        block[:, 3 * k : 3 * k + 3] = np.eye(3) / h
        block[:, 3 * (k - 1) : 3 * k] = -np.eye(3) / h
        rows.append(block)
        rhs += [0.0, 0.0, 0.0]
    a, b = np.vstack(rows), np.array(rhs)
    forces = slice(3 * n, size)

    def objective(s):
        return h * float(s[forces] @ s[forces])

    def gradient(s):
        g = np.zeros(size)
        g[forces] = 2 * h * s[forces]
        return g

    start = np.zeros(size)
    start[0 : 3 * n : 3] = np.linspace(0, 1, n)
    return objective, gradient, a, b, start


def run_scipy(n, budget):
    from scipy.optimize import minimize

    objective, gradient, a, b, start = dense_pieces(n)
    began = time.perf_counter()

    def stop(_):
        if time.perf_counter() - began > budget:
            raise StopIteration

    out = minimize(
        objective,
        start,
        jac=gradient,
        method="SLSQP",
        callback=stop,
        constraints=[{"type": "eq", "fun": lambda s: a @ s - b, "jac": lambda s: a}],
        options={"maxiter": 1000, "ftol": 1e-14},
    )
    return 0.0, time.perf_counter() - began, objective(out.x)


def run_nlopt(n, budget):
    import nlopt

    objective, gradient, a, b, start = dense_pieces(n)
    began = time.perf_counter()
    opt = nlopt.opt(nlopt.LD_SLSQP, len(start))

    def f(s, grad):
        if grad.size:
            grad[:] = gradient(s)
        return objective(s)

    def constraint(result, s, grad):
        result[:] = a @ s - b
        if grad.size:
            grad[:] = a

    opt.set_min_objective(f)
    opt.add_equality_mconstraint(constraint, np.full(len(b), 1e-10))
    opt.set_ftol_rel(1e-14)
    opt.set_maxtime(budget)
    try:
        s = opt.optimize(start)
    except Exception:  # nlopt's own failure codes
        s = start
    return 0.0, time.perf_counter() - began, objective(s)


def run_casadi(n, budget):
    import casadi

    began = time.perf_counter()
    h = 1.0 / (n - 1)
    opti = casadi.Opti()
    x = opti.variable(3, n)
    f = opti.variable(3, n - 2)
    acceleration = (x[:, 2:] - 2 * x[:, 1:-1] + x[:, :-2]) / h**2
    opti.subject_to(acceleration - f - casadi.repmat(casadi.DM(G), 1, n - 2) == 0)
    opti.subject_to(x[:, 0] == 0)
    opti.subject_to(x[:, -1] == casadi.DM([1, 0, 0]))
    opti.subject_to(x[:, 1] - x[:, 0] == 0)
    opti.subject_to(x[:, -1] - x[:, -2] == 0)
    opti.minimize(h * casadi.sumsqr(f))
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "max_cpu_time": budget})
    setup = time.perf_counter() - began
    solution = opti.solve()
    return setup, time.perf_counter() - began, float(solution.value(h * casadi.sumsqr(f)))


def run_project(n, budget):
    began = time.perf_counter()
    trajectory = solve(problem(n))
    return trajectory.setup_seconds, time.perf_counter() - began, trajectory.objective


def ipopt_obstacles(flight, n):
    """``(setup s, solve s, objective, status)`` of IPOPT (CasADi, MUMPS) on the
    floor-and-sphere flight at ``n`` samples, from the sideways guess: straight along x,
    bowed 0.4 along y round the sphere, on the floor."""
    import casadi

    h = (flight.end - flight.start) / (n - 1)
    began = time.perf_counter()
    opti = casadi.Opti()
    x = opti.variable(3, n)
    f = opti.variable(3, n - 2)
    gravity = casadi.repmat(casadi.DM(flight.gravity), 1, n - 2)
    accel = (x[:, 2:] - 2 * x[:, 1:-1] + x[:, :-2]) / h**2
    opti.subject_to(flight.mass * accel - f - flight.mass * gravity == 0)
    for t, value in flight.positions:
        opti.subject_to(x[:, round((t - flight.start) / h)] == casadi.DM(value))
    for t, value in flight.velocities:
        k = max(round((t - flight.start) / h), 1)
        opti.subject_to((x[:, k] - x[:, k - 1]) / h == casadi.DM(value))
    for point, normal in flight.planes:
        normal = casadi.DM(normal)
        opti.subject_to(casadi.mtimes(normal.T, x - casadi.repmat(casadi.DM(point), 1, n)) >= 0)
    for center, radius in flight.spheres:
        offset = x - casadi.repmat(casadi.DM(center), 1, n)
        opti.subject_to(casadi.sum1(offset**2) >= radius**2)
    objective = h * casadi.sumsqr(f)
    opti.minimize(objective)
    s = np.linspace(0.0, 1.0, n)
    opti.set_initial(x, np.vstack([s, 0.4 * np.sin(np.pi * s), np.zeros(n)]))
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes"})
    setup = time.perf_counter() - began
    began = time.perf_counter()
    try:
        solution = opti.solve()
        value, status = float(solution.value(objective)), "converged"
    except RuntimeError:
        value, status = float(opti.debug.value(objective)), "failed"
    return setup, time.perf_counter() - began, value, status


def cli_flight(spec_text, n, folder):
    """``(wall s, status, objective)`` of ``assemble spacetime`` on the flight at ``n``."""
    spec = Path(folder) / f"flight_{n}.toml"
    spec.write_text(spec_text.replace("samples = 101", f"samples = {n}"))
    began = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "assembly", "spacetime", spec, "-o", spec.with_suffix("")],
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - began
    if done.returncode not in (0, 1):
        sys.exit(f"spacetime failed at n = {n}: {done.stderr.strip()}")
    report = json.loads((spec.with_suffix("") / "report.json").read_text())
    return wall, report["status"], report["objective"]


def obstacle_flights(sizes, runs, ipopt):
    spec = Path(__file__).resolve().parents[1] / "meshes" / "flight_obstacles.toml"
    flight = load_spacetime(spec)
    header = f"{'n':>7s} {'API wall s':>10s} {'CLI wall s':>10s} {'status':>14s} {'objective':>12s}"
    header += f" {'iterations':>10s}"
    if ipopt:
        header += (
            f" {'IPOPT setup+solve s':>20s} {'objective':>12s} {'status':>9s} {'CLI/IPOPT':>9s}"
        )
    print(header)
    with tempfile.TemporaryDirectory() as folder:
        for n in sizes:
            walls, cli = [], []
            for _ in range(runs):
                began = time.perf_counter()
                trajectory = solve_best(replace(flight, samples=n))
                walls.append(time.perf_counter() - began)
                cli.append(cli_flight(spec.read_text(), n, folder))
            wall, status, _ = sorted(cli)[len(cli) // 2]
            line = (
                f"{n:7d} {np.median(walls):10.2f} {wall:10.2f} {status:>14s} "
                f"{trajectory.objective:12.6f} {trajectory.iterations:10d}"
            )
            if ipopt:
                found = sorted(
                    (ipopt_obstacles(flight, n) for _ in range(runs)), key=lambda r: r[0] + r[1]
                )
                setup, solve_seconds, value, done = found[len(found) // 2]
                total = setup + solve_seconds
                line += (
                    f" {setup:9.2f}+{solve_seconds:<9.2f} {value:12.6f} {done:>9s} "
                    f"{wall / total:9.2f}"
                )
            print(line, flush=True)


def sphere_flight(count, samples, seed):
    """The text of a spec: the floor flight of ``flight_obstacles.toml`` among ``count``
    random spheres, none of them over either end."""
    spec = Path(__file__).resolve().parents[1] / "meshes" / "flight_obstacles.toml"
    text = spec.read_text().split('[[constraints]]\ntype = "avoid_sphere"')[0]
    text = text.replace("samples = 101", f"samples = {samples}")
    rng = np.random.default_rng(seed)
    centers = rng.uniform([0.1, -0.4, 0.0], [0.9, 0.4, 0.5], size=(4 * count, 3))
    radii = rng.uniform(0.03, 0.15, size=4 * count)
    ends = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    gap = np.linalg.norm(centers[:, None] - ends, axis=2).min(axis=1) - radii
    keep = np.flatnonzero(gap > 0.02)[:count]
    entries = "".join(
        f'\n[[constraints]]\ntype = "avoid_sphere"\ncenter = {c.tolist()}\nradius = {r}\n'
        for c, r in zip(np.round(centers[keep], 4), np.round(radii[keep], 4), strict=True)
    )
    return text + entries


def sphere_flights(count, sizes, seeds):
    print(f"{'n':>5s} {'seed':>4s} {'status':>13s} {'wall s':>7s} {'peak MB':>8s} stdout lines")
    with tempfile.TemporaryDirectory() as folder:
        for n in sizes:
            for seed in seeds:
                spec = Path(folder) / f"spheres_{n}_{seed}.toml"
                spec.write_text(sphere_flight(count, n, seed))
                outputs = spec.with_suffix(".stdout"), spec.with_suffix(".stderr")
                began = time.perf_counter()
                with open(outputs[0], "w") as stdout, open(outputs[1], "w") as stderr:
                    child = subprocess.Popen(
                        [
                            sys.executable,
                            "-m",
                            "assembly",
                            "spacetime",
                            spec,
                            "-o",
                            spec.with_suffix(""),
                        ],
                        stdout=stdout,
                        stderr=stderr,
                    )
                    _, _, usage = os.wait4(child.pid, 0)
                wall = time.perf_counter() - began
                out, err = (path.read_text() for path in outputs)
                if not out:
                    sys.exit(f"spacetime failed on {spec.name}: {err.strip()}")
                status = out.split(",")[0].removeprefix("spacetime: ")
                print(
                    f"{n:5d} {seed:4d} {status:>13s} {wall:7.2f} {usage.ru_maxrss / 1024:8.0f} "
                    f"{len(out.splitlines())}",
                    flush=True,
                )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+")
    parser.add_argument("--budget", type=float, default=60.0)
    parser.add_argument("--obstacles", action="store_true")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--ipopt", action="store_true", help="with --obstacles: IPOPT beside")
    parser.add_argument("--spheres", type=int, help="random spheres, through the CLI")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--quick", action="store_true", help="small sizes, one run: under a minute")
    args = parser.parse_args()
    if args.quick:
        args.sizes, args.runs, args.budget = (
            args.sizes or ([101, 401] if args.obstacles else [50, 100]),
            1,
            2.0,
        )
    if args.spheres:
        sphere_flights(args.spheres, args.sizes or [61], args.seeds)
        return
    if args.obstacles:
        obstacle_flights(args.sizes or [101, 1601, 10001, 100001], args.runs, args.ipopt)
        return
    args.sizes = args.sizes or [50, 200, 1000, 5000, 20000, 100000]
    methods = [
        ("project sqp", run_project),
        ("scipy SLSQP", run_scipy),
        ("nlopt LD_SLSQP", run_nlopt),
    ]
    try:
        import casadi  # noqa: F401

        methods.append(("casadi ipopt", run_casadi))
    except ImportError:
        print("casadi is not installed: no IPOPT rows")
    header = ("n", "method", "setup s", "total s", "objective", "rel error")
    print("{:>7s} {:16s} {:>8s} {:>9s} {:>14s} {:>10s}".format(*header))
    slow = set()
    for n in args.sizes:
        reference = exact(n)
        for name, run in methods:
            if name in slow:
                print(f"{n:7d} {name:16s} {'skipped: slower than the budget before':>44s}")
                continue
            setup, total, objective = run(n, args.budget)
            error = abs(objective - reference) / reference
            print(
                f"{n:7d} {name:16s} {setup:8.3f} {total:9.3f} {objective:14.8f} {error:10.1e}",
                flush=True,
            )
            if total > args.budget:
                slow.add(name)


if __name__ == "__main__":
    main()
