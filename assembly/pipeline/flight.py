"""``spacetime``: the least-force flight of a particle (Witkin & Kass); writes
``trajectory.csv`` and ``report.json``."""

import io
import time
from argparse import Namespace
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from assembly.core.status import Status, time_limit_message
from assembly.dynamics.particle import Particle, Trajectory, solve
from assembly.dynamics.particle_spec import load_spacetime
from assembly.dynamics.search import solve_best
from assembly.io.reports import report_json
from assembly.pipeline.options import checked_iterations, checked_seconds
from assembly.pipeline.outputs import check_output, written
from assembly.pipeline.progress import SILENT, Progress, frames
from assembly.pipeline.summary import Summary
from energies.tolerances import DYNAMICS_ROUNDOFF, DYNAMICS_VIOLATION, FEASIBLE_VIOLATION

DEFAULT_ITERATIONS = 50  # of the SQP


@dataclass
class FlightOutcome:
    summary: Summary
    problem: Particle
    trajectory: Trajectory


def flight_status(problem: Particle, trajectory: Trajectory) -> Status:
    """``time_limit`` where the search stopped at its time limit, else ``infeasible``
    where a constraint or the dynamics are violated (beyond ``FEASIBLE_VIOLATION``, and
    ``DYNAMICS_VIOLATION`` of the weight or the dynamics' round-off, whichever is
    larger), else ``converged`` where the SQP stopped by its step rule, else
    ``max_iterations``.

    The dynamics ``m (x_{i+1} - 2 x_i + x_{i-1}) / h^2`` of positions that are exact to
    the last bit still err by ``DYNAMICS_ROUNDOFF`` of ``m |x| / h^2``: the round-off of
    a converged flight, which at a small step (many samples) passes a share of the
    weight."""
    g = float(np.linalg.norm(problem.gravity)) or 1.0
    h = problem.step
    reach = float(np.abs(trajectory.x).max(initial=0.0))
    roundoff = DYNAMICS_ROUNDOFF * problem.mass * reach / h**2
    feasible = trajectory.constraint_violation <= FEASIBLE_VIOLATION and (
        trajectory.dynamics_violation <= max(DYNAMICS_VIOLATION * problem.mass * g, roundoff)
    )
    if trajectory.time_limited:
        return Status.TIME_LIMIT
    if not feasible:
        return Status.INFEASIBLE
    return Status.CONVERGED if trajectory.converged else Status.MAX_ITERATIONS


def trajectory_csv(trajectory: Trajectory) -> str:
    """``t,x,y,z,fx,fy,fz``, a row per sample, every digit kept."""
    table = io.StringIO()
    np.savetxt(
        table,
        np.hstack([trajectory.t[:, None], trajectory.x, trajectory.f]),
        delimiter=",",
        header="t,x,y,z,fx,fy,fz",
        comments="",
        fmt="%.17g",
    )
    return table.getvalue()


def fly(
    spec_path: str | Path,
    output: str | Path | None = None,
    *,
    max_iterations: int = DEFAULT_ITERATIONS,
    max_seconds: float | None = None,
    render: bool = False,
    animate: bool = False,
    progress: Progress = SILENT,
) -> FlightOutcome:
    """Solve a spacetime spec; where ``output`` is given, write its folder (``render``:
    ``trajectory.png`` and ``forces.png``, ``animate``: ``trajectory.gif``)."""
    if output is not None:
        check_output(output)
    problem = load_spacetime(spec_path)
    checked_iterations(spec_path, max_iterations)
    seconds = checked_seconds(spec_path, max_seconds)
    if problem.spheres or problem.meshes:
        trajectory = solve_best(problem, max_iterations=max_iterations, max_seconds=seconds)
    else:
        deadline = None if seconds is None else time.perf_counter() + seconds
        trajectory = solve(problem, max_iterations=max_iterations, deadline=deadline)
    status = flight_status(problem, trajectory)
    report = {
        "command": "spacetime",
        "spec": str(Path(spec_path).resolve()),
        "status": status,
        "samples": problem.samples,
        "objective": trajectory.objective,
        "dynamics_violation": trajectory.dynamics_violation,
        "constraint_violation": trajectory.constraint_violation,
        "iterations": trajectory.iterations,
        "seconds": trajectory.seconds,
    }
    if trajectory.time_limited and seconds is not None:
        report["message"] = time_limit_message(seconds)
    lines = [
        f"spacetime: {status}, objective {trajectory.objective:.6f}, "
        f"{problem.samples} samples, {trajectory.iterations} iterations, "
        f"{trajectory.seconds:.3f} s; dynamics violation {trajectory.dynamics_violation:.1e}, "
        f"constraint violation {trajectory.constraint_violation:.1e}"
        + (f"; {report['message']}" if "message" in report else "")
    ]
    summary = Summary("spacetime", status, report, lines)
    if output is not None:
        files = {"trajectory.csv": trajectory_csv(trajectory), "report.json": report_json(report)}
        summary.folder = folder = written(output, files)
        if render or animate:
            from assembly.viz import pictures

            if render:
                progress.line(f"rendering {folder / 'trajectory.png'} and {folder / 'forces.png'}")
                pictures.render_trajectory(
                    problem, trajectory, folder / "trajectory.png", folder / "forces.png"
                )
            if animate:
                pictures.animate_trajectory(
                    problem,
                    trajectory,
                    folder / "trajectory.gif",
                    progress=frames(progress, folder / "trajectory.gif"),
                )
    return FlightOutcome(summary, problem, trajectory)


def from_arguments(args: Namespace, progress: Progress = SILENT) -> FlightOutcome:
    return fly(
        args.spec,
        args.output,
        max_iterations=args.max_iterations,
        max_seconds=args.max_seconds,
        render=args.render,
        animate=args.animate,
        progress=progress,
    )
