"""``check``: a spec read, snapped and built, its freedoms counted at the start; nothing
solved, nothing written."""

from argparse import Namespace
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from assembly.core.analysis import diagnose
from assembly.core.elimination import NotFactored
from assembly.core.status import Status
from assembly.pipeline.prepare import Prepared, prepare
from assembly.pipeline.progress import SILENT, Progress, stage
from assembly.pipeline.run_summary import constraint_label, feature_lines, sliding_line
from assembly.pipeline.summary import Summary, plural


@dataclass
class CheckOutcome:
    summary: Summary
    prepared: Prepared


def check_spec(
    spec_path: str | Path,
    *,
    method: str | None = None,
    snap: float | None = None,
    progress: Progress = SILENT,
) -> CheckOutcome:
    """Validate a spec and count what it leaves free at its start: the summary's lines
    name the features, the freedoms per part and the redundant constraints. Its status
    is ``valid``: the spec is good (a bad one raises ``InputError``)."""
    prepared = prepare(spec_path, method, snap, progress)
    spec, problem = prepared.spec, prepared.problem
    lines = [
        f"{spec.path}: {plural(len(spec.parts), 'part')}, "
        f"{plural(len(spec.constraints), 'constraint')}, {plural(problem.size, 'unknown')}, "
        f"method {prepared.method}",
        *feature_lines(spec),
        *[
            f"fitted {fitted.name} into scan {fitted.scan.name}: {fitted.made.status}, fixed there"
            for fitted in spec.fits
        ],
    ]
    report: dict = {"command": "check", "spec": str(spec.path)}
    try:
        with stage(progress, "counted the freedoms"):
            diagnosis = diagnose(problem, problem.initial_state())
    except NotFactored as error:
        lines.append(f"freedoms not counted: {error}")
        return CheckOutcome(Summary("check", Status.VALID, report, lines), prepared)
    counts = diagnosis.freedoms.counts
    lines.append(f"{plural(diagnosis.dof, 'degree')} of freedom left")
    lines += [f"  {diagnosis.freedoms.part(int(k)).describe()}" for k in np.flatnonzero(counts)]
    if diagnosis.parameters:
        lines.append(f"  parameters the constraints leave free: {', '.join(diagnosis.parameters)}")
    lines += sliding_line(diagnosis.dof - int(counts.sum()) - diagnosis.parameter_dof)
    named = dict.fromkeys(
        constraint_label(spec, prepared.placement, f) for f in diagnosis.redundant
    )
    lines += [f"  redundant: {label}" for label in named]
    if not diagnosis.redundancy_complete:
        lines.append(
            "  redundant: not all searched at this start, where constraints are not yet "
            "satisfied; `assemble run` reports them at the solution"
        )
    report.update(dof_total=diagnosis.dof, redundant=list(named))
    return CheckOutcome(Summary("check", Status.VALID, report, lines), prepared)


def from_arguments(args: Namespace, progress: Progress = SILENT) -> CheckOutcome:
    return check_spec(args.spec, method=args.method, snap=args.snap, progress=progress)
