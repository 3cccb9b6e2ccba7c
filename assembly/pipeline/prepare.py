"""A spec made ready to solve: read, snapped and built, its method chosen and checked
against its hard constraints, its ``[solver]`` options read; shared by ``run``,
``check`` and ``motion``."""

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from assembly.core.errors import InputError
from assembly.core.problem import Problem
from assembly.pipeline.options import checked_seconds, checked_snap
from assembly.pipeline.progress import SILENT, Progress, stage
from assembly.piping.fabrication import Fabrication
from assembly.solvers import get_solver
from assembly.solvers.nlopt_adapter import NloptSolver
from assembly.spec import build_problem, load_spec
from assembly.spec.building import Placement
from assembly.spec.parts import UNITS
from assembly.spec.reading import Spec
from assembly.spec.scan_parts import ScanFit
from assembly.spec.snap import TWIST_STEP_DEG, snap_mates
from energies.tolerances import ANGLE_TOLERANCE_DEG, DEFAULT_TOLERANCE, FABRICATION_TOLERANCE_MM

DEFAULT_METHOD = "newton"


@dataclass
class Prepared:
    """A spec read, snapped and built: its problem, where each constraint lives in it,
    and the method that will solve it."""

    spec: Spec
    problem: Problem
    placement: Placement
    method: str


def prepare(
    spec_path: str | Path,
    method: str | None = None,
    snap: float | None = None,
    progress: Progress = SILENT,
) -> Prepared:
    """Read, snap and build a spec; every failure is an ``InputError``. ``method`` and
    ``snap`` override the spec's ``[solver]``."""
    with stage(progress, f"read {spec_path}"):
        spec = load_spec(spec_path, lambda fitted: _told(progress, fitted))
    name = spec.solver.get("method", DEFAULT_METHOD) if method is None else method
    where = "--method" if method is not None else "solver.method"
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


def _told(progress: Progress, fitted: ScanFit) -> None:
    """Tell ``progress`` of a fit into a scan as it ends."""
    result = fitted.made
    progress.line(
        f"fitted {fitted.name} into {fitted.scan.name} ({result.status}, "
        f"{fitted.points} points): {result.seconds:.1f} s"
    )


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


def fabrication(spec: Spec) -> Fabrication:
    """What a rounded route may miss by at a joint: ``[solver] fabrication_tolerance``
    (the spec's length units; default ``FABRICATION_TOLERANCE_MM`` in them) and
    ``angle_tolerance`` (degrees; default ``ANGLE_TOLERANCE_DEG``)."""
    default = FABRICATION_TOLERANCE_MM / UNITS.get(spec.units or "mm", 1.0)
    return Fabrication(
        float(spec.solver.get("fabrication_tolerance", default)),
        math.radians(float(spec.solver.get("angle_tolerance", ANGLE_TOLERANCE_DEG))),
    )
