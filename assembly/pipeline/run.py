"""``run``: a spec read, snapped, built, solved (and rounded where it has parameters),
reported and written: ``poses.json``, ``report.json``, ``assembly.glb``, and for
parameterized parts ``cutlist.csv``, ``bom.csv`` and ``pipeline.pcf``."""

from argparse import Namespace
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from assembly.core.errors import InputError
from assembly.core.part import Part
from assembly.core.problem import Problem
from assembly.core.status import Status
from assembly.io.gltf import glb_bytes
from assembly.io.reports import poses_json, report_json
from assembly.pipeline import pictures
from assembly.pipeline.options import checked_seconds, checked_snap
from assembly.pipeline.outputs import written
from assembly.pipeline.progress import SILENT, Progress, iterations, stage
from assembly.pipeline.run_report import parameter_report, parameter_status, run_report
from assembly.pipeline.run_summary import captions, run_lines
from assembly.pipeline.summary import Summary
from assembly.piping.cutlist import BOM_COLUMNS, CUTLIST_COLUMNS, csv_text, cutlist
from assembly.piping.pcf import pcf_text
from assembly.piping.rounding import Rounding, solve_rounded, solved_parts
from assembly.solvers import get_solver
from assembly.solvers.nlopt_adapter import NloptSolver
from assembly.solvers.result import SolveResult
from assembly.spec import build_problem, load_spec
from assembly.spec.building import Placement
from assembly.spec.reading import Spec
from assembly.spec.snap import TWIST_STEP_DEG, snap_mates
from energies.tolerances import DEFAULT_TOLERANCE, residual_limit

DEFAULT_METHOD = "newton"


@dataclass
class Prepared:
    """A spec read, snapped and built: its problem, where each constraint lives in it,
    and the method that will solve it."""

    spec: Spec
    problem: Problem
    placement: Placement
    method: str


@dataclass
class Solved:
    """A prepared spec solved: the rounding (its continuous and rounded solves), the
    final problem and result, the parts as solved (generated parts at their solved
    parameters), and the energy tolerance the solve used."""

    rounding: Rounding
    problem: Problem
    result: SolveResult
    parts: list[Part]
    tolerance: float


@dataclass
class RunOutcome:
    """What ``run_spec`` returns: the summary, and what it solved."""

    summary: Summary
    prepared: Prepared
    solved: Solved

    @property
    def poses(self) -> dict[str, np.ndarray]:
        """``{part: world_from_part (4, 4)}`` of every part, fixed ones too."""
        return self.solved.result.poses or {}


def prepare(
    spec_path: str | Path,
    method: str | None = None,
    snap: float | None = None,
    progress: Progress = SILENT,
) -> Prepared:
    """Read, snap and build a spec; every failure is an ``InputError``. ``method`` and
    ``snap`` override the spec's ``[solver]``."""
    with stage(progress, f"read {spec_path}"):
        spec = load_spec(spec_path)
    name = method or spec.solver.get("method", DEFAULT_METHOD)
    where = "--method" if method else "solver.method"
    try:
        solver = get_solver(name)
    except ValueError as error:
        raise InputError(spec.path, where, str(error)) from None
    distance = checked_snap(spec_path, snap)
    distance = distance if distance is not None else spec.solver.get("snap", 0.0)
    step = spec.solver.get("snap_twist", TWIST_STEP_DEG)
    for entry, place in snap_mates(spec, distance, step) if distance > 0 else []:
        spec.add(entry, place, snapped=True)
    spec.solver["snap"] = distance  # the distance in effect, for the report
    with stage(progress, f"built {len(spec.parts)} parts and {len(spec.constraints)} constraints"):
        problem, placement = build_problem(spec)
    _check_hard(spec, problem, solver, name)
    return Prepared(spec, problem, placement, name)


def _check_hard(spec: Spec, problem: Problem, solver: object, name: str) -> None:
    """An ``InputError`` on the first hard constraint where the method cannot take them."""
    hard = [c for c in spec.constraints if c.hard]
    if not hard:
        return
    try:
        if isinstance(solver, NloptSolver):
            solver.check_hard(problem)
        elif not getattr(solver, "takes_hard", False):
            raise ValueError(
                f"method {name!r} cannot take hard constraints; use 'sqp' or nlopt:LD_SLSQP"
            )
    except ValueError as error:
        raise InputError(spec.path, f"{hard[0].where}.hard", str(error)) from None


def solver_options(spec: Spec, max_seconds: float | None = None) -> dict[str, Any]:
    """The options of ``solve_rounded`` that a spec's ``[solver]`` gives: ``tolerance``,
    and ``max_iterations`` and ``max_seconds`` where set (``max_seconds``, from
    ``--max-seconds``, over the spec's)."""
    options: dict[str, Any] = {"tolerance": float(spec.solver.get("tolerance", DEFAULT_TOLERANCE))}
    if "max_iterations" in spec.solver:
        options["max_iterations"] = int(spec.solver["max_iterations"])
    seconds = max_seconds if max_seconds is not None else spec.solver.get("max_seconds")
    if seconds is not None:
        options["max_seconds"] = checked_seconds(spec.path, seconds)
    return options


def solve(
    prepared: Prepared, max_seconds: float | None = None, progress: Progress = SILENT
) -> Solved:
    """Solve a prepared spec: the continuous solve, then, where it has parameters with
    steps, rounded and solved again (``assembly.piping.rounding``)."""
    options = solver_options(prepared.spec, max_seconds)
    tolerance = options["tolerance"]
    with stage(progress, f"solved ({prepared.method})"):
        rounding = solve_rounded(
            prepared.problem,
            prepared.method,
            residual_limit(tolerance),
            callback=iterations(progress),
            **options,
        )
    problem, result = rounding.problem, rounding.result
    parts = prepared.spec.parts
    if problem.parameters:
        parts = solved_parts(problem, result.state, rounding.continuous.state)
    return Solved(rounding, problem, result, parts, tolerance)


def run_spec(
    spec_path: str | Path,
    output: str | Path | None = None,
    *,
    method: str | None = None,
    snap: float | None = None,
    max_seconds: float | None = None,
    render: bool = False,
    animate: bool = False,
    view: str = "iso",
    labels: bool = False,
    progress: Progress = SILENT,
) -> RunOutcome:
    """Solve a spec and report it; where ``output`` is given, write its folder (and with
    ``render``/``animate`` its picture and animation, parts named with ``labels``)."""
    prepared = prepare(spec_path, method, snap, progress)
    solved = solve(prepared, max_seconds, progress)
    spec, problem, result = prepared.spec, solved.problem, solved.result
    with stage(progress, "counted the freedoms"):
        report = run_report(spec, problem, prepared.placement, result, solved.tolerance)
    rows = cutlist(solved.parts)
    if rows:
        report["parameters"] = parameter_report(solved.rounding, rows)
        report["status"] = parameter_status(report, solved.tolerance)
    summary = Summary("run", Status(report["status"]), report, run_lines(report))
    if output is not None:
        world_from_part = problem.world_from_part(result.state)
        files: dict[str, str | bytes] = {
            "poses.json": poses_json(problem.names, world_from_part),
            "report.json": report_json(report),
            "assembly.glb": glb_bytes(solved.parts, world_from_part),
        }
        if rows:
            files["cutlist.csv"] = csv_text(rows, CUTLIST_COLUMNS)
            files["bom.csv"] = csv_text(report["parameters"]["bom"], BOM_COLUMNS)
            pcf = pcf_text(spec.name, solved.parts, result.poses or {})
            if pcf is not None:
                files["pipeline.pcf"] = pcf
        with stage(progress, f"wrote {output}/"):
            summary.folder = written(output, files)
        shown = captions(report) if labels else False
        if render:
            pictures.assembly(
                summary.folder, solved.parts, result.poses or {}, spec.name, view, shown, progress
            )
        if animate:
            path = [problem.poses(record.state) for record in result.history]
            pictures.solver_path(summary.folder, solved.parts, path, spec.name, view, progress)
    return RunOutcome(summary, prepared, solved)


def from_arguments(args: Namespace, progress: Progress = SILENT) -> RunOutcome:
    """``run_spec`` of the command line's (or a batch job's) arguments."""
    return run_spec(
        args.spec,
        args.output,
        method=args.method,
        snap=args.snap,
        max_seconds=args.max_seconds,
        render=args.render,
        animate=args.animate,
        view=args.view,
        labels=args.labels,
        progress=progress,
    )
