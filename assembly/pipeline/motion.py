"""``motion``: a spec solved as ``run`` solves it (or a run's output folder read back),
then its free parts flown into their places; writes ``report.json``, ``motion.csv``,
``motion.glb`` and, unless told not to, ``motion.gif``."""

import time
from argparse import Namespace
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from assembly.core.errors import InputError
from assembly.core.limits import MAX_EXPLODE, MAX_MAGNITUDE
from assembly.core.part import Part
from assembly.core.status import Status, time_limit_message
from assembly.dynamics.motion.files import motion_csv, motion_glb, motion_report
from assembly.dynamics.motion.plan import Flight, Motion, plan
from assembly.dynamics.motion.sampled import motion_path
from assembly.io.readback import read_poses, read_report, read_scene_parts
from assembly.io.reports import report_json
from assembly.pipeline import pictures
from assembly.pipeline.options import checked_positive, checked_seconds
from assembly.pipeline.outputs import check_output, written
from assembly.pipeline.prepare import fabrication, prepare
from assembly.pipeline.progress import SILENT, Progress, stage, steps
from assembly.pipeline.run import solve
from assembly.pipeline.run_report import earned, judges_mates
from assembly.pipeline.summary import LISTED, Summary, plural
from energies.tolerances import CONTACT_DEPTH

GIF_FRAMES_PER_FLIGHT = 6
DIRECTION_PLACES = 3  # decimals of a flight's unit direction in the summary
GIF_FRAMES_MORE = 12
GIF_FRAMES_MOST = 240


@dataclass
class Assembled:
    """What a motion starts from: the parts, their solved poses, which are fixed, and
        the rough layout to start from (or None for exploded starts), and the status its solve
    earned: no part is flown into an assembly whose solve failed."""

    name: str
    parts: list[Part]
    poses: dict[str, np.ndarray]
    fixed: np.ndarray
    layout: dict[str, np.ndarray] | None
    status: Status


@dataclass
class MotionOutcome:
    summary: Summary
    assembled: Assembled
    motion: Motion


def solved_spec(
    spec_path: Path, from_layout: bool, max_seconds: float | None, progress: Progress
) -> Assembled:
    """A spec solved as ``run`` solves it."""
    prepared = prepare(spec_path, progress=progress)
    solved = solve(prepared, max_seconds, progress)
    problem, result = solved.problem, solved.result
    spec = prepared.spec
    rounded = solved.rounding.misfit is not None
    _, status = earned(
        spec,
        problem,
        prepared.placement,
        result,
        solved.tolerance,
        fabrication(spec),
        rounded,
        judges_mates(spec),
    )
    layout = None
    if from_layout:
        layout = dict(zip(problem.names, spec.world_from_part, strict=True))
    poses = problem.poses(result.state)
    return Assembled(spec.name, solved.parts, poses, problem.fixed, layout, status)


def solved_folder(folder: Path, from_layout: bool) -> Assembled:
    """The output folder of a run: its scene, poses and the fixed parts its report names."""
    if from_layout:
        raise InputError(folder, "--from-layout", "a run's folder holds no layout; give the spec")
    report = read_report(folder)
    if report.get("command") != "run" or not isinstance(report.get("fixed"), list):
        raise InputError(folder, "report.json", "not the report of a run")
    poses = read_poses(folder)
    parts = read_scene_parts(folder, list(poses))
    if len(parts) != len(poses):
        raise InputError(folder / "assembly.glb", "scene", "does not hold every part of poses.json")
    fixed = np.array([part.name in report["fixed"] for part in parts])
    try:
        status = Status(str(report.get("status")))
    except ValueError:
        raise InputError(folder / "report.json", "status", "not a status of a run") from None
    return Assembled(str(report.get("name", folder.name)), parts, poses, fixed, None, status)


def check_floor(source: Path, assembled: Assembled, floor: float) -> None:
    """An ``InputError`` on ``--floor`` where a free part's place reaches below
    ``floor`` (world z, mm): no path can end there and keep above it."""
    for part, fixed in zip(assembled.parts, assembled.fixed, strict=True):
        pose = assembled.poses[part.name]
        lowest = float((part.mesh.vertices @ pose[:3, :3].T + pose[:3, 3])[:, 2].min())
        if not fixed and lowest < floor - CONTACT_DEPTH * part.size:
            raise InputError(
                source,
                "--floor",
                f"{floor:g} mm is above the place of {part.name}, which reaches down to "
                f"z = {lowest:.4g} mm; every free part's place must lie above the floor",
            )


def motion_lines(report: dict) -> list[str]:
    """What ``motion`` prints: its status, the smallest clearance, each flight."""
    parts = report["parts"]
    lines = [
        f"{report['name']}: motion {report['status']}, {plural(len(parts), 'part')} flown in "
        f"{report['seconds']:.1f} s" + (f"; {report['message']}" if "message" in report else ""),
    ]
    if parts:
        least = min(parts, key=lambda p: p["clearance"])
        lines.append(
            f"smallest clearance {least['clearance']:.3g} mm ({least['part']}); straight "
            f"interpolation's {min(p['straight_clearance'] for p in parts):.3g} mm"
        )
    for entry in parts[:LISTED]:
        direction = ", ".join(f"{round(v, DIRECTION_PLACES) + 0.0:g}" for v in entry["direction"])
        lines.append(
            f"  {entry['order'] + 1}. {entry['part']}: in along ({direction}), effort "
            f"{entry['effort']:.3g} N^2 s, clearance {entry['clearance']:.3g} mm, {entry['status']}"
        )
    if len(parts) > LISTED:
        lines.append(f"  and {len(parts) - LISTED} more (report.json lists them)")
    if report["stuck"]:
        lines.append("no way out for: " + ", ".join(report["stuck"]))
    return lines


def fly_in(
    source: str | Path,
    output: str | Path | None = None,
    *,
    explode: float = 2.0,
    from_layout: bool = False,
    floor: float | None = None,
    max_seconds: float | None = None,
    render: bool = True,
    progress: Progress = SILENT,
) -> MotionOutcome:
    """Fly the free parts of ``source`` (a spec, or a run's output folder) into place;
    where ``output`` is given, write its folder (and with ``render`` ``motion.gif``)."""
    source = Path(source)
    checked_positive(source, "--explode", explode)
    if explode > MAX_EXPLODE:
        raise InputError(
            source, "--explode", f"expected at most {MAX_EXPLODE:g} part sizes, got {explode:g}"
        )
    if floor is not None and not abs(floor) <= MAX_MAGNITUDE:
        raise InputError(
            source,
            "--floor",
            f"expected a height from -{MAX_MAGNITUDE:g} to {MAX_MAGNITUDE:g}, got {floor}",
        )
    seconds = checked_seconds(source, max_seconds)
    if output is not None:
        check_output(output)
    began = time.perf_counter()
    if source.is_dir():
        assembled = solved_folder(source, from_layout)
    else:
        assembled = solved_spec(source, from_layout, seconds, progress)
    if floor is not None:
        check_floor(source, assembled, floor)

    tell = steps(progress)

    def flown(flight: Flight, total: int) -> None:
        tell(f"flew {flight.part} ({flight.order + 1} of {total}), {flight.status}")

    if not assembled.status.success:
        return unflown(assembled, output, time.perf_counter() - began)
    with stage(progress, "planned the motion"):
        motion = plan(
            assembled.parts,
            assembled.poses,
            assembled.fixed,
            explode=explode,
            layout=assembled.layout,
            floor=floor,
            deadline=None if seconds is None else began + seconds,
            on_flight=flown,
        )
    report = motion_report(motion, time.perf_counter() - began)
    report["name"] = assembled.name
    converged = report["status"] is Status.CONVERGED
    if seconds is not None and not converged and time.perf_counter() >= began + seconds:
        report["message"] = time_limit_message(seconds)  # a flight's path stopped short
    summary = Summary("motion", report["status"], report, motion_lines(report))
    if output is not None:
        files: dict[str, str | bytes] = {
            "report.json": report_json(report),
            "motion.csv": motion_csv(motion),
            "motion.glb": motion_glb(assembled.parts, assembled.poses, motion),
        }
        summary.folder = written(output, files)
        if render and motion.flights:
            count = len(motion.flights)
            pictures.solver_path(
                summary.folder,
                assembled.parts,
                motion_path(assembled.parts, assembled.poses, motion),
                assembled.name,
                "iso",
                progress,
                name="motion.gif",
                frame_count=min(GIF_FRAMES_PER_FLIGHT * count + GIF_FRAMES_MORE, GIF_FRAMES_MOST),
            )
    return MotionOutcome(summary, assembled, motion)


def unflown(assembled: Assembled, output: str | Path | None, seconds: float) -> MotionOutcome:
    """The outcome of a motion into an assembly whose solve failed: no flight, the
    assembly's status, and only ``report.json`` written."""
    motion = Motion([], [], 0.0, 0)
    report = motion_report(motion, seconds)
    del report["duration"], report["samples"]
    report["name"] = assembled.name
    report["status"] = assembled.status
    report["message"] = (
        f"the assembly's solve ended {assembled.status}, so no part was flown "
        "(assemble run says which constraint it misses)"
    )
    summary = Summary("motion", assembled.status, report, motion_lines(report))
    if output is not None:
        summary.folder = written(output, {"report.json": report_json(report)})
    return MotionOutcome(summary, assembled, motion)


def from_arguments(args: Namespace, progress: Progress = SILENT) -> MotionOutcome:
    return fly_in(
        args.spec,
        args.output,
        explode=args.explode,
        from_layout=args.from_layout,
        floor=args.floor,
        max_seconds=args.max_seconds,
        render=not args.no_render,
        progress=progress,
    )
