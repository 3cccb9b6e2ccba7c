"""``view``: an output folder of any command shown, as its report's ``command`` says:
in a window where there is a display, else as ``view.png`` in the folder."""

from argparse import Namespace
from collections.abc import Callable
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import numpy as np

from assembly.core.errors import InputError
from assembly.core.status import Status
from assembly.io.readback import needed, read_poses, read_report, read_scene, read_scene_parts
from assembly.pipeline.progress import SILENT, Progress
from assembly.pipeline.run_summary import captions
from assembly.pipeline.summary import Summary


@dataclass
class ViewOutcome:
    summary: Summary
    picture: Path | None  # the PNG written where there was no display


def _png(written: str | PathLike[str] | None) -> Path | None:
    """The picture written where there was no display, or None where a window showed it."""
    return None if written is None else Path(written)


def _run(folder: Path, report: dict, view: str, labels: bool) -> Path | None:
    from assembly.viz import pictures

    poses = read_poses(folder)
    parts = read_scene_parts(folder, list(poses))
    pose_of = {p.name: poses[p.name] for p in parts}
    shown = captions(report) if labels else False
    return _png(pictures.view(parts, pose_of, folder / "view.png", view=view, labels=shown))


def _motion(folder: Path, report: dict, view: str, labels: bool) -> Path | None:
    from assembly.viz import pictures

    if report.get("parts") == [] and not (folder / "motion.glb").exists():
        raise InputError(
            folder / "report.json", "parts", f"nothing to show: {report.get('message', '')}"
        )
    parts, poses = read_scene(folder, "motion.glb")
    return _png(pictures.view(parts, poses, folder / "view.png", view=view, labels=labels))


def _fit(folder: Path, report: dict, view: str, labels: bool) -> Path | None:
    from assembly.pipeline.fit import fit_surfaces
    from assembly.viz import pictures

    poses = read_poses(folder)
    files = report.get("files", {})
    if not isinstance(files, dict) or not poses:
        raise InputError(folder / "report.json", "files", "names no part and target")
    moving, fixed, implicit = fit_surfaces(
        *(str(files.get(k, report.get(k, ""))) for k in ("part", "target"))
    )
    after = next(iter(poses.values()))
    return _png(pictures.view_fit(moving, fixed, after, implicit, folder / "view.png", view=view))


def _spacetime(folder: Path, report: dict, view: str, labels: bool) -> Path | None:
    from assembly.dynamics.particle_spec import load_spacetime
    from assembly.viz import pictures

    if not isinstance(report.get("spec"), str):
        raise InputError(folder / "report.json", "spec", "names no spacetime spec")
    problem = load_spacetime(report["spec"])
    try:
        table = np.loadtxt(needed(folder, "trajectory.csv"), delimiter=",", skiprows=1, ndmin=2)
    except ValueError as error:
        raise InputError(folder / "trajectory.csv", "rows", f"not a trajectory: {error}") from None
    if table.shape[1] != 7 or len(table) != problem.samples:
        raise InputError(folder / "trajectory.csv", "rows", "not the trajectory of its spec")
    return _png(
        pictures.view_trajectory(problem, table[:, 1:4], table[:, 4:7], folder / "view.png")
    )


def _identify(folder: Path, report: dict, view: str, labels: bool) -> Path | None:
    from assembly.pipeline.fit import fit_surfaces
    from assembly.viz import pictures

    files = report.get("files")
    candidates = report.get("candidates")
    if not isinstance(files, dict) or not isinstance(candidates, list) or not candidates:
        raise InputError(folder / "report.json", "candidates", "names no part to show")
    best, meshes = candidates[0], files.get("candidates")
    part = best.get("part") if isinstance(best, dict) else None
    mesh = meshes.get(part) if isinstance(meshes, dict) and isinstance(part, str) else None
    if not isinstance(mesh, str) or not isinstance(files.get("scan"), str):
        raise InputError(folder / "report.json", "files", "names no mesh of the best part")
    part, scan, implicit = fit_surfaces(mesh, files["scan"])
    try:
        pose = np.asarray(best["pose"], dtype=float).reshape(4, 4)
    except (KeyError, TypeError, ValueError) as error:
        raise InputError(folder / "report.json", "candidates[0].pose", str(error)) from None
    return _png(pictures.view_fit(part, scan, pose, implicit, folder / "view.png", view=view))


def _batch(folder: Path) -> InputError:
    """The refusal of a batch's folder, which holds one folder a job: it names them."""
    jobs = sorted(p.name for p in folder.iterdir() if (p / "report.json").is_file())
    return InputError(
        folder,
        "results.jsonl",
        "a batch's folder holds a folder a job; view one of them"
        + (f": {', '.join(str(folder / job) for job in jobs[:3])}" if jobs else ""),
    )


SHOWN: dict[str, Callable[[Path, dict, str, bool], Path | None]] = {
    "run": _run,
    "fit": _fit,
    "spacetime": _spacetime,
    "motion": _motion,
    "identify": _identify,
}


def view_folder(
    folder: str | Path, *, view: str = "iso", labels: bool = False, progress: Progress = SILENT
) -> ViewOutcome:
    """Show an output folder of ``run``, ``fit``, ``spacetime``, ``motion`` or
    ``identify`` (the scan with the best part at its pose); a batch's folder is refused
    with the names of its jobs' folders."""
    folder = Path(folder)
    if (folder / "results.jsonl").is_file() and not (folder / "report.json").is_file():
        raise _batch(folder)
    report = read_report(folder)
    command = report.get("command", "run")
    show = SHOWN.get(command) if isinstance(command, str) else None
    if show is None:
        raise InputError(
            folder / "report.json",
            "command",
            f"{command!r} is not an output of {', '.join(SHOWN)}; `assemble view` shows those",
        )
    picture = show(folder, report, view, labels)
    lines = [f"no display: wrote {picture}"] if picture else []
    return ViewOutcome(Summary("view", Status.SHOWN, {"command": "view"}, lines), picture)


def from_arguments(args: Namespace, progress: Progress = SILENT) -> ViewOutcome:
    return view_folder(args.folder, view=args.view, labels=args.labels, progress=progress)
