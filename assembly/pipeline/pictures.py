"""The pictures a command writes into its output folder, each announced to its
``Progress``; pyvista is imported only when a picture is drawn."""

from pathlib import Path

import numpy as np

from assembly.core.part import Part
from assembly.pipeline.progress import Progress, frames


def assembly(
    folder: Path,
    parts: list[Part],
    poses: dict[str, np.ndarray],
    title: str,
    view: str,
    labels: dict[str, str] | bool,
    progress: Progress,
    scans: list[np.ndarray] | None = None,
) -> Path:
    """``assembly.png``: the parts at their poses, off-screen, among the points of
    ``scans`` (``(n, 3)`` each, world frame)."""
    from assembly.viz import pictures

    path = folder / "assembly.png"
    progress.line(f"rendering {path}")
    pictures.render(parts, poses, path, title=title, view=view, labels=labels, scans=scans or [])
    return path


def solver_path(
    folder: Path,
    parts: list[Part],
    path_of_poses: list[dict[str, np.ndarray]],
    title: str,
    view: str,
    progress: Progress,
    name: str = "assembly.gif",
    frame_count: int | None = None,
) -> Path:
    """An animation of the parts along a path of poses (the solver's, or a motion's)."""
    from assembly.viz import pictures

    path = folder / name
    pictures.animate(
        parts,
        path_of_poses,
        path,
        frames=frame_count or pictures.GIF_FRAMES,
        title=title,
        view=view,
        progress=frames(progress, path),
    )
    return path
