"""``view``: an output folder of any command shown, as its report's ``command`` says:
in a window where there is a display, else as ``view.png`` in the folder."""

from argparse import Namespace
from collections.abc import Callable
from dataclasses import dataclass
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


def _run(folder: Path, report: dict, view: str, labels: bool) -> Path | None:
    from assembly.viz import pictures

    poses = read_poses(folder)
    parts = read_scene_parts(folder, list(poses))
    pose_of = {p.name: poses[p.name] for p in parts}
    shown = captions(report) if labels else False
    return pictures.view(parts, pose_of, folder / "view.png", view=view, labels=shown)


def _motion(folder: Path, report: dict, view: str, labels: bool) -> Path | None:
    from assembly.viz import pictures

    parts, poses = read_scene(folder, "motion.glb")
    return pictures.view(parts, poses, folder / "view.png", view=view, labels=labels)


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
    return pictures.view_fit(moving, fixed, after, implicit, folder / "view.png", view=view)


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
    return pictures.view_trajectory(problem, table[:, 1:4], table[:, 4:7], folder / "view.png")


SHOWN: dict[str, Callable[[Path, dict, str, bool], Path | None]] = {
    "run": _run,
    "fit": _fit,
    "spacetime": _spacetime,
    "motion": _motion,
}


def view_folder(
    folder: str | Path, *, view: str = "iso", labels: bool = False, progress: Progress = SILENT
) -> ViewOutcome:
    """Show an output folder of ``run``, ``fit``, ``spacetime`` or ``motion``."""
    folder = Path(folder)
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
    return ViewOutcome(Summary("view", Status.CONVERGED, {"command": "view"}, lines), picture)


def from_arguments(args: Namespace, progress: Progress = SILENT) -> ViewOutcome:
    return view_folder(args.folder, view=args.view, labels=args.labels, progress=progress)
