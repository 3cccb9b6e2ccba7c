"""Pictures with pyvista: the assembled parts, and the solver's path as an animation.

Meshes stay in part coordinates; each actor is posed by its ``user_matrix``. Without a
display, rendering is off-screen (EGL or OSMesa, as the VTK build offers).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
import trimesh

from assembly.core.interrupts import held_interrupts
from assembly.viz import VIEWS
from energies.rotations import exp, log
from energies.tolerances import DRAWN_SCALE_FLOOR

if TYPE_CHECKING:
    from assembly.core.part import Part
    from assembly.dynamics.particle import Particle, Trajectory
    from energies.implicit import MeshImplicit, PointsImplicit

PathLike = str | os.PathLike[str]
Poses = Mapping[str, npt.ArrayLike]  # world_from_part (4, 4) by part name
Drawn = trimesh.Trimesh | np.ndarray  # a mesh, or the points (n, 3) of a cloud
Progress = Callable[[int, int], object]  # called with (frames done, frames in all)

PALETTE = [
    "#4c72b0",
    "#dd8452",
    "#55a868",
    "#c44e52",
    "#8172b3",
    "#937860",
    "#da8bc3",
    "#8c8c8c",
    "#ccb974",
    "#64b5cd",
]


@contextlib.contextmanager
def whole(path: PathLike) -> Iterator[Path]:
    """A temporary name beside ``path`` (same suffix) to write a picture to; renamed to
    ``path`` when the block succeeds, removed when it fails: no half-written picture."""
    path = Path(path)
    partial = path.with_name(f".{path.stem}.partial{path.suffix}")
    try:
        yield partial
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)


def has_display() -> bool:
    """Whether there is a display (X11 or Wayland) to open windows on."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _pyvista():
    """pyvista, imported with Ctrl-C held: VTK's native modules, interrupted as they
    load, can end the process in a segmentation fault."""
    if not has_display():
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    with held_interrupts():
        import pyvista

    pyvista.OFF_SCREEN = not has_display()
    return pyvista


TRANSLUCENT_SIZE = 3.0  # parts this many times the median part's size are drawn see-through
TRANSLUCENT_OPACITY = 0.3
GIF_FRAMES = 36
GIF_HOLD_MS = 1200  # the last frame stays this long
GIF_FRAME_MS = 70


def _surface(pv, mesh):
    """A pyvista surface of a triangle mesh (vertices and faces only, no metadata), or
    the points of an ``(n, 3)`` array."""
    if isinstance(mesh, np.ndarray):
        return pv.PolyData(np.ascontiguousarray(mesh, dtype=float))
    return pv.PolyData.from_regular_faces(np.asarray(mesh.vertices), np.asarray(mesh.faces))


def _plotter(pv, off_screen, size, smooth=True):
    """A white plotter; ``smooth``: supersampled (a still picture). Frames of an animation
    are rendered without multisampling, which costs a software renderer 4 times as much."""
    plotter = pv.Plotter(off_screen=off_screen, window_size=size)
    plotter.set_background("white")
    plotter.render_window.SetMultiSamples(0)
    if smooth:
        plotter.enable_anti_aliasing("ssaa")
    return plotter


def _bounds(points):
    """``(6,)`` bounds ``[x0, x1, y0, y1, z0, z1]`` of ``points (n, 3)``."""
    return np.column_stack([points.min(axis=0), points.max(axis=0)]).ravel()


def _large(parts):
    """``(P,)`` whether each part is ``TRANSLUCENT_SIZE`` times the median part's size or
    more (of three parts or more)."""
    sizes = np.array([part.size for part in parts])
    return sizes >= TRANSLUCENT_SIZE * np.median(sizes) if len(parts) > 2 else sizes < 0


def world_bounds(parts: Sequence[Part], poses: Poses) -> np.ndarray:
    """``(6,)`` bounds of the parts at ``poses`` that are not large (``_large``; all where
    every part is), from their bounding boxes' corners, posed: the camera frames them,
    and a plate under them runs out of the picture."""
    large = _large(parts)
    corners = []
    for part in (p for p, big in zip(parts, large, strict=True) if not big or large.all()):
        pose = np.asarray(poses[part.name])
        box = trimesh.bounds.corners(part.mesh.bounds)
        corners.append(box @ pose[:3, :3].T + pose[:3, 3])
    return _bounds(np.concatenate(corners))


def _frame(plotter, bounds, view):
    """Point the camera from ``view`` (one of ``VIEWS``) at ``bounds (6,)``, all in frame."""
    if view not in VIEWS:
        raise ValueError(f"unknown view {view!r}; known: {', '.join(VIEWS)}")
    {
        "iso": plotter.view_isometric,
        "top": plotter.view_xy,
        "front": plotter.view_xz,
        "side": plotter.view_yz,
    }[view]()
    plotter.reset_camera(bounds=bounds)
    plotter.renderer.camera_set = True  # else the first render frames every actor again


def _add_parts(pv, plotter, parts, poses, show_ports=True, labels=False):
    """Add one actor per part (and port arrows); returns ``{name: [actors]}``.

    ``labels``: name every part at its centre; a dict ``{part: text}`` gives the text
    of the parts it holds (the others show their names).

    A part ``TRANSLUCENT_SIZE`` times the median part's size or more (a plate, a
    frame) is drawn see-through, so that it hides none of the smaller parts.
    """
    actors = {}
    large = _large(parts)
    for k, part in enumerate(parts):
        matrix = np.asarray(poses[part.name])
        colour = PALETTE[k % len(PALETTE)]
        actor = plotter.add_mesh(
            _surface(pv, part.mesh),
            color=colour,
            smooth_shading=False,
            specular=0.2,
            opacity=TRANSLUCENT_OPACITY if large[k] else 1.0,
        )
        actor.user_matrix = matrix
        actors[part.name] = [actor]
        if show_ports:
            for port in part.ports.values():
                arrow = pv.Arrow(
                    start=port.origin,
                    direction=port.axis,
                    scale=0.25 * part.size,
                    tip_length=0.3,
                    tip_radius=0.12,
                    shaft_radius=0.04,
                )
                port_actor = plotter.add_mesh(arrow, color="black")
                port_actor.user_matrix = matrix
                actors[part.name].append(port_actor)
    if labels:
        centres = [
            (np.asarray(poses[part.name]) @ np.append(part.mesh.bounds.mean(axis=0), 1.0))[:3]
            for part in parts
        ]
        captions = labels if isinstance(labels, dict) else {}
        plotter.add_point_labels(
            np.array(centres),
            [captions.get(part.name, part.name) for part in parts],
            font_size=11,
            point_size=1,
            shape_opacity=0.6,
            always_visible=True,
        )
    return actors


def render(
    parts: Sequence[Part],
    poses: Poses,
    path: PathLike,
    size: tuple[int, int] = (1280, 960),
    title: str | None = None,
    view: str = "iso",
    labels: bool | Mapping[str, str] = False,
    scans: Sequence[np.ndarray] = (),
) -> None:
    """Write a PNG of the parts at ``poses`` ``{name: world_from_part}``, framed on them
    all, with the points ``(n, 3)`` of each of ``scans`` (world frame) about them."""
    pv = _pyvista()
    with held_interrupts():
        plotter = _plotter(pv, True, size)
        for points in scans:
            _add_fit_target(pv, plotter, np.asarray(points, dtype=float))
        _add_parts(pv, plotter, parts, poses, labels=labels)
        if title:
            plotter.add_text(title, font_size=12, color="black")
        _frame(plotter, world_bounds(parts, poses), view)
        with whole(path) as partial:
            plotter.screenshot(str(partial))
        plotter.close()


def along_path(path_of_poses: Sequence[Poses], frames: int) -> list[dict[str, np.ndarray]]:
    """``frames`` poses spread evenly along a path, rotations interpolated on SO(3)."""
    names = list(path_of_poses[0])
    stack = np.array([[np.asarray(step[name]) for name in names] for step in path_of_poses])
    out = []
    for position in np.linspace(0.0, len(stack) - 1, frames):
        k = min(int(position), len(stack) - 2) if len(stack) > 1 else 0
        s = position - k
        a, b = stack[k], stack[min(k + 1, len(stack) - 1)]
        relative = log(b[:, :3, :3] @ np.swapaxes(a[:, :3, :3], 1, 2))
        frame = a.copy()
        frame[:, :3, :3] = exp(s * relative) @ a[:, :3, :3]
        frame[:, :3, 3] = (1 - s) * a[:, :3, 3] + s * b[:, :3, 3]
        out.append(dict(zip(names, frame, strict=True)))
    return out


def write_gif(
    images: Sequence[np.ndarray],
    path: PathLike,
    frame_ms: int = GIF_FRAME_MS,
    hold_ms: int = GIF_HOLD_MS,
) -> None:
    """Write RGB frames ``[(h, w, 3) uint8]`` as a looping GIF, on the palette of the last."""
    from PIL import Image

    palette = Image.fromarray(images[-1]).quantize(colors=255, method=Image.Quantize.MEDIANCUT)
    frames = [
        Image.fromarray(image).quantize(palette=palette, dither=Image.Dither.NONE)
        for image in images
    ]
    durations = [frame_ms] * (len(frames) - 1) + [hold_ms]
    with whole(path) as partial:
        frames[0].save(partial, save_all=True, append_images=frames[1:], duration=durations, loop=0)


def _frames(plotter, count, pose, progress):
    """Render ``count`` frames, calling ``pose(k)`` to place the actors for frame ``k``."""
    images = []
    for k in range(count):
        with held_interrupts():
            pose(k)
            plotter.render()
            images.append(plotter.screenshot(None, return_img=True))
        if progress is not None:
            progress(k + 1, count)
    return images


def animate(
    parts: Sequence[Part],
    path_of_poses: Sequence[Poses],
    path: PathLike,
    size: tuple[int, int] = (640, 480),
    frames: int = GIF_FRAMES,
    title: str | None = None,
    view: str = "iso",
    progress: Progress | None = None,
) -> None:
    """Write a GIF of the parts moving along a list of ``{name: world_from_part}``,
    framed on the parts all along the path; ``progress(done, total)`` after each frame."""
    pv = _pyvista()
    plotter = _plotter(pv, True, size, smooth=False)
    actors = _add_parts(pv, plotter, parts, path_of_poses[-1], show_ports=False)
    if title:
        plotter.add_text(title, font_size=11, color="black")
    steps = along_path(path_of_poses, frames)
    bounds = np.array([world_bounds(parts, poses) for poses in steps])
    _frame(plotter, _union(bounds), view)

    def pose(k):
        for name, group in actors.items():
            for actor in group:
                actor.user_matrix = steps[k][name]

    write_gif(_frames(plotter, frames, pose, progress), path)
    plotter.close()


def _union(bounds):
    """The bounds ``(6,)`` that hold every row of ``(k, 6)`` bounds."""
    return np.column_stack([bounds[:, 0::2].min(axis=0), bounds[:, 1::2].max(axis=0)]).ravel()


def view(
    parts: Sequence[Part],
    poses: Poses,
    png_path: PathLike,
    view: str = "iso",
    labels: bool | Mapping[str, str] = False,
) -> PathLike | None:
    """An interactive window where there is a display; otherwise a PNG at ``png_path``."""
    if not has_display():
        render(parts, poses, png_path, view=view, labels=labels)
        return png_path
    pv = _pyvista()
    plotter = _plotter(pv, False, (1280, 960))
    _add_parts(pv, plotter, parts, poses, labels=labels)
    _frame(plotter, world_bounds(parts, poses), view)
    plotter.show()
    return None


def _vertices(surface):
    """``(n, 3)``: the points of a point cloud, or a mesh's vertices."""
    return surface if isinstance(surface, np.ndarray) else surface.vertices


def _moved(surface, pose):
    if isinstance(surface, np.ndarray):
        return surface @ pose[:3, :3].T + pose[:3, 3]
    return surface.copy().apply_transform(pose)


def _add_fit_target(pv, plotter, target):
    if isinstance(target, np.ndarray):
        plotter.add_mesh(_surface(pv, target), color="grey", point_size=2, opacity=0.5)
    else:
        plotter.add_mesh(_surface(pv, target), color="lightgrey", opacity=0.35)


def render_fit(
    part: Drawn,
    target: Drawn,
    before: np.ndarray,
    after: np.ndarray,
    implicit: MeshImplicit | PointsImplicit,
    path: PathLike,
    size: tuple[int, int] = (1600, 800),
    view: str = "iso",
    show: bool = False,
) -> None:
    """Two views, before and after a fit: the target in grey, the part (a mesh or points)
    coloured by its distance to the target, each panel framed on its own content and on
    its own colour scale (up to the 95th percentile of its distances, with a bar). ``show``: in a
    window instead of a PNG at ``path``."""
    pv = _pyvista()
    plotter = pv.Plotter(off_screen=not show, window_size=size, shape=(1, 2))
    plotter.render_window.SetMultiSamples(0)
    plotter.set_background("white")
    moved = {"before": _moved(part, before), "after": _moved(part, after)}
    points = {k: _vertices(v) for k, v in moved.items()}
    target_points = _vertices(target)
    for column, title in enumerate(("before", "after")):
        plotter.subplot(0, column)
        distance = np.abs(implicit.side_implicit(points[title])[0])
        limit = max(float(np.percentile(distance, 95)), DRAWN_SCALE_FLOOR)
        _add_fit_target(pv, plotter, target)
        surface = _surface(pv, moved[title])
        surface["distance"] = distance
        plotter.add_mesh(
            surface,
            scalars="distance",
            cmap="viridis",
            clim=(0.0, limit),
            point_size=4,
            scalar_bar_args={
                "title": f"distance {title}",
                "color": "black",
                "fmt": "%.2e",
                "n_labels": 4,
                "position_x": 0.15,
                "width": 0.7,
                "label_font_size": 14,
                "title_font_size": 16,
            },
        )
        plotter.add_text(
            f"{title}: rms {np.sqrt(np.mean(distance**2)):.3g}", font_size=12, color="black"
        )
        _frame(plotter, _union(np.array([_bounds(points[title]), _bounds(target_points)])), view)
    _finish(plotter, path, show)


def _finish(plotter, path, show):
    if show:
        plotter.show()
    else:
        with held_interrupts():
            with whole(path) as partial:
                plotter.screenshot(str(partial))
            plotter.close()


def view_fit(
    part: Drawn,
    target: Drawn,
    after: np.ndarray,
    implicit: MeshImplicit | PointsImplicit,
    png_path: PathLike,
    view: str = "iso",
) -> PathLike | None:
    """``render_fit`` from the part's own frame to ``after``: in a window where there is
    a display, else a PNG at ``png_path`` (returned)."""
    shown = has_display()
    render_fit(part, target, np.eye(4), after, implicit, png_path, view=view, show=shown)
    return None if shown else png_path


def animate_fit(
    part: Drawn,
    target: Drawn,
    path_of_poses: Sequence[np.ndarray],
    path: PathLike,
    size: tuple[int, int] = (640, 480),
    title: str | None = None,
    progress: Progress | None = None,
) -> None:
    """A GIF of the part (a mesh or points) moving along ``path_of_poses [(4, 4)]`` onto
    the target."""
    pv = _pyvista()
    plotter = _plotter(pv, True, size, smooth=False)
    _add_fit_target(pv, plotter, target)
    actor = plotter.add_mesh(_surface(pv, part), color=PALETTE[1], point_size=3)
    if title:
        plotter.add_text(title, font_size=11, color="black")
    steps = [step["part"] for step in along_path([{"part": p} for p in path_of_poses], GIF_FRAMES)]
    part_points, target_points = _vertices(part), _vertices(target)
    boxes = [_moved(part_points, pose) for pose in steps] + [target_points]
    _frame(plotter, _union(np.array([_bounds(b) for b in boxes])), "iso")

    def pose(k):
        actor.user_matrix = steps[k]

    write_gif(_frames(plotter, len(steps), pose, progress), path)
    plotter.close()


def _obstacles(pv, plotter, problem, extent):
    for center, radius in problem.spheres:
        plotter.add_mesh(
            pv.Sphere(radius=radius, center=center, theta_resolution=48, phi_resolution=48),
            color="#c44e52",
            opacity=0.5,
        )
    for point, normal in problem.planes:
        plotter.add_mesh(
            pv.Plane(center=point, direction=normal, i_size=extent, j_size=extent),
            color="#cccccc",
            opacity=0.6,
        )
    for implicit, _ in problem.meshes:
        plotter.add_mesh(
            pv.PolyData.from_regular_faces(implicit.vertices, implicit.faces),
            color="#c44e52",
            opacity=0.5,
        )


def render_trajectory(
    problem: Particle,
    trajectory: Trajectory,
    path: PathLike,
    forces_path: PathLike,
    size: tuple[int, int] = (1280, 960),
) -> None:
    """The path with force arrows and obstacles (PNG), and a plot of the forces (PNG)."""
    title = f"objective {trajectory.objective:.4f}"
    _path_picture(problem, trajectory.x, trajectory.f, title, path, size, show=False)
    plot_forces(trajectory.t, trajectory.f, trajectory.objective, forces_path)


def view_trajectory(
    problem: Particle, x: np.ndarray, f: np.ndarray, png_path: PathLike
) -> PathLike | None:
    """The path of ``x (n, 3)`` with forces ``f (n, 3)``: in a window where there is a
    display, else a PNG at ``png_path`` (returned)."""
    shown = has_display()
    _path_picture(problem, x, f, "spacetime path", png_path, (1280, 960), show=shown)
    return None if shown else png_path


def _path_picture(problem, x, f, title, path, size, show):
    pv = _pyvista()
    x, f = np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(f, dtype=float)
    extent = 1.5 * float(np.ptp(x, axis=0).max() or 1.0)
    plotter = _plotter(pv, not show, size)
    _obstacles(pv, plotter, problem, extent)
    plotter.add_mesh(pv.lines_from_points(x).tube(radius=0.004 * extent), color="#4c72b0")
    every = max(1, len(x) // 30)
    magnitude = np.linalg.norm(f, axis=1)
    scale = 0.15 * extent / max(float(magnitude.max()), DRAWN_SCALE_FLOOR)
    arrows = pv.PolyData(x[::every])
    arrows["force"] = f[::every] * scale
    arrows["length"] = magnitude[::every] * scale
    plotter.add_mesh(
        arrows.glyph(
            orient="force",
            scale="length",
            factor=1.0,
            geom=pv.Arrow(shaft_radius=0.02, tip_radius=0.06),
        ),
        color="#dd8452",
    )
    plotter.add_text(title, font_size=12, color="black")
    plotter.view_isometric()
    plotter.reset_camera()
    _finish(plotter, path, show)


def plot_forces(t: np.ndarray, f: np.ndarray, objective: float, path: PathLike) -> None:
    """A PNG of the force's magnitude and components over time ``t (n,)``, ``f (n, 3)``,
    at the interior samples where forces live."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot

    t, f = t[1:-1], f[1:-1]
    figure, axes = pyplot.subplots(figsize=(8, 4.5), dpi=120)
    axes.plot(t, np.linalg.norm(f, axis=1), color="black", linewidth=2, label="|f|")
    for k, (name, colour) in enumerate(zip("xyz", PALETTE, strict=False)):
        axes.plot(t, f[:, k], color=colour, linewidth=1.2, label=f"f{name}")
    axes.axhline(0.0, color="#999999", linewidth=0.6)
    axes.set_xlabel("t (s)")
    axes.set_ylabel("force (N)")
    axes.set_title(f"forces of the least-effort path, objective {objective:.4f}")
    axes.grid(alpha=0.3)
    axes.legend(loc="best", frameon=False)
    figure.tight_layout()
    with whole(path) as partial:
        figure.savefig(partial)
    pyplot.close(figure)


def animate_trajectory(
    problem: Particle,
    trajectory: Trajectory,
    path: PathLike,
    size: tuple[int, int] = (640, 480),
    frames: int = GIF_FRAMES * 2,
    progress: Progress | None = None,
) -> None:
    """A GIF of the particle in flight along its path."""
    pv = _pyvista()
    x = trajectory.x
    extent = 1.5 * float(np.ptp(x, axis=0).max() or 1.0)
    plotter = _plotter(pv, True, size, smooth=False)
    _obstacles(pv, plotter, problem, extent)
    plotter.add_mesh(pv.lines_from_points(x), color="#4c72b0", line_width=2)
    ball = plotter.add_mesh(pv.Sphere(radius=0.03 * extent), color="#55a868")
    plotter.view_isometric()
    plotter.reset_camera()
    samples = np.linspace(0, len(x) - 1, frames).round().astype(int)

    def pose(k):
        ball.position = x[samples[k]]

    write_gif(_frames(plotter, frames, pose, progress), path, frame_ms=40)
    plotter.close()
