"""``fit``: a part (a mesh or a point cloud) fitted onto a target (a mesh or a point
cloud) by the ``fit`` energy; writes ``poses.json`` and ``report.json``."""

from argparse import Namespace
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from assembly.core.errors import InputError
from assembly.core.limits import MAX_MAGNITUDE, file_problem
from assembly.core.status import time_limit_message
from assembly.fitting.fit import MIN_INLIERS, FitResult, fit
from assembly.fitting.precision import plus_minus
from assembly.fitting.scans import Cloud, load_surface
from assembly.io.reports import poses_json, report_json
from assembly.pipeline.options import checked_samples, checked_seconds
from assembly.pipeline.outputs import check_output, written
from assembly.pipeline.progress import SILENT, Progress, frames, steps
from assembly.pipeline.summary import Summary
from assembly.solvers import get_solver, time_limit
from assembly.spec.checker import read_toml
from assembly.spec.kinds import DESCRIBED, kind_of
from energies.implicit import MeshImplicit, PointsImplicit

LOSS_NAMES = ("truncated", "huber", "cauchy", "none")


@dataclass
class FitOutcome:
    summary: Summary
    result: FitResult
    part: trimesh.Trimesh | np.ndarray  # the moving part: a mesh, or points (n, 3)
    target: trimesh.Trimesh | np.ndarray


def surface_file(path: str | Path) -> trimesh.Trimesh | Cloud:
    """A mesh, or the ``Cloud`` of a point-cloud file; an ``InputError`` where it is
    neither (a spec given where a mesh is wanted says which command takes it)."""
    problem = file_problem(path)
    if problem:
        raise InputError(path, "mesh", problem)
    if Path(path).suffix.lower() == ".toml":
        kind = kind_of(read_toml(path))
        what = DESCRIBED[kind] + f", for `assemble {kind}`" if kind else "a TOML file"
        raise InputError(path, "mesh", f"{what}, not a mesh or a point cloud")
    try:
        return load_surface(path)
    except Exception as error:  # trimesh and numpy raise many kinds on a corrupt file
        raise InputError(path, "mesh", f"cannot read: {error}") from None


def fit_surfaces(
    part_path: str | Path, target_path: str | Path
) -> tuple[
    trimesh.Trimesh | np.ndarray, trimesh.Trimesh | np.ndarray, MeshImplicit | PointsImplicit
]:
    """``(part, target, the target's implicit)`` of two files: meshes, or the ``(n, 3)``
    points of a point cloud; an ``InputError`` naming the file where one cannot serve."""
    part, target = surface_file(part_path), surface_file(target_path)
    implicit: MeshImplicit | PointsImplicit
    try:
        if isinstance(target, Cloud):
            implicit = PointsImplicit(target.points, target.normals)
        else:
            implicit = MeshImplicit(target)
    except ValueError as error:
        raise InputError(target_path, "mesh", str(error)) from None
    moving = part.points if isinstance(part, Cloud) else part
    fixed = target.points if isinstance(target, Cloud) else target
    return moving, fixed, implicit


def measured(result: FitResult, size: float) -> dict:
    """What a report gives of a fit (``fit``'s, and a run's fits into scans): its samples,
    rms and the rms of the nearest 80% (target units), inlier share and distance,
    iterations, seconds, noise, symmetry, pose covariance (6x6: translation in target
    units, then rotation in radians, target frame) and its 95% half-widths
    (``plus_minus``), the part's free axes judged in its ``size`` (target units)."""
    return {
        "samples": result.samples,
        "rms": result.rms,
        "trimmed_rms": result.trimmed_rms,
        "inliers": result.inliers,
        "inlier_distance": result.inlier_distance,
        "iterations": result.iterations,
        "seconds": result.seconds,
        "noise": result.noise,
        "symmetry": result.symmetry,
        "covariance": result.covariance.tolist(),
        "plus_minus": plus_minus(result.covariance, result.free, size),
    }


def _size(part: trimesh.Trimesh | np.ndarray) -> float:
    """The diagonal of a part's bounding box (its units), a mesh's or a cloud's."""
    points = part if isinstance(part, np.ndarray) else part.vertices
    return float(np.linalg.norm(np.ptp(points, axis=0))) or 1.0


def fit_files(
    part_path: str | Path,
    target_path: str | Path,
    output: str | Path | None = None,
    *,
    method: str = "newton",
    samples: int = 10_000,
    loss: str = "truncated",
    trim: float = 0.0,
    inlier_distance: float | None = None,
    min_inliers: float | None = None,
    max_seconds: float | None = None,
    render: bool = False,
    animate: bool = False,
    view: str = "iso",
    progress: Progress = SILENT,
) -> FitOutcome:
    """Fit the part of ``part_path`` onto the target of ``target_path``; where ``output``
    is given, write its folder (``render``: ``fit.png``, ``animate``: ``fit.gif``)."""
    if output is not None:
        check_output(output)
    moving, fixed, implicit = fit_surfaces(part_path, target_path)
    try:
        get_solver(method)
    except ValueError as error:
        raise InputError(part_path, "--method", str(error)) from None
    checked_samples(part_path, samples, moving if isinstance(moving, np.ndarray) else None)
    if inlier_distance is not None and not 0 < inlier_distance <= MAX_MAGNITUDE:
        raise InputError(
            part_path,
            "--inlier-distance",
            f"expected a positive length up to {MAX_MAGNITUDE:g}, got {inlier_distance}",
        )
    if min_inliers is not None and not 0 <= min_inliers <= 1:
        raise InputError(
            part_path, "--min-inliers", f"expected a share from 0 to 1, got {min_inliers}"
        )
    if not 0 <= trim < 0.5:
        raise InputError(part_path, "--trim", f"expected a fraction below one half, got {trim}")
    if loss not in LOSS_NAMES:
        raise InputError(
            part_path, "--loss", f"unknown loss {loss!r}; known: {', '.join(LOSS_NAMES)}"
        )
    shares = MIN_INLIERS if min_inliers is None else min_inliers
    seconds = checked_seconds(part_path, max_seconds)
    try:
        result = fit(
            moving,
            fixed,
            samples=samples,
            method=method,
            loss=None if loss == "none" else loss,
            trim=trim,
            implicit=implicit,
            inlier_distance=inlier_distance,
            min_inliers=shares,
            max_seconds=seconds,
            on_stage=steps(progress),
        )
    except ValueError as error:
        raise InputError(part_path, "fit", str(error)) from None
    stem = Path(part_path).stem
    report = {
        "command": "fit",
        "status": result.status,
        "part": str(part_path),
        "target": str(target_path),
        "files": {
            "part": str(Path(part_path).resolve()),
            "target": str(Path(target_path).resolve()),
        },
        "method": method,
        "loss": loss,
        "min_inliers": shares,
        "candidates": result.candidates,
        "ambiguous": result.ambiguous,
        "alternatives": [
            {"world_from_part": pose.tolist(), "rms": rms} for pose, rms in result.alternatives
        ],
        **measured(result, _size(moving)),
    }
    limit = time_limit(method, seconds)
    if result.time_limited and limit is not None:
        report["message"] = time_limit_message(limit)
    note = f", noise {result.noise:.3g}" + (f", {result.symmetry}" if result.symmetry else "")
    lines = [
        f"fit {stem} onto {Path(target_path).stem}: {result.status}, rms {result.rms:.3e} "
        f"(nearest 80%: {result.trimmed_rms:.3e}), {100 * result.inliers:.1f}% of "
        f"{result.samples} samples within {result.inlier_distance:.3g}, "
        f"{result.iterations} iterations, {result.seconds:.2f} s{note}"
        + (f"; {report['message']}" if "message" in report else "")
    ]
    summary = Summary("fit", result.status, report, lines)
    if output is not None:
        files = {
            "poses.json": poses_json([stem], [result.world_from_part]),
            "report.json": report_json(report),
        }
        summary.folder = folder = written(output, files)
        if render or animate:
            from assembly.viz import pictures

            if render:
                progress.line(f"rendering {folder / 'fit.png'}")
                pictures.render_fit(
                    moving,
                    fixed,
                    np.eye(4),
                    result.world_from_part,
                    implicit,
                    folder / "fit.png",
                    view=view,
                )
            if animate:
                pictures.animate_fit(
                    moving,
                    fixed,
                    [np.eye(4), *result.path],
                    folder / "fit.gif",
                    title=f"fit {stem}",
                    progress=frames(progress, folder / "fit.gif"),
                )
    return FitOutcome(summary, result, moving, fixed)


def from_arguments(args: Namespace, progress: Progress = SILENT) -> FitOutcome:
    return fit_files(
        args.part,
        args.target,
        args.output,
        method=args.method,
        samples=args.samples,
        loss=args.loss,
        trim=args.trim,
        inlier_distance=args.inlier_distance,
        min_inliers=args.min_inliers,
        max_seconds=args.max_seconds,
        render=args.render,
        animate=args.animate,
        view=args.view,
        progress=progress,
    )
