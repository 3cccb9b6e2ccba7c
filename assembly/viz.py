"""Pictures with pyvista: the assembled parts, and the solver's path as an animation.

Meshes stay in part coordinates; each actor is posed by its ``user_matrix``. Without a
display, rendering is off-screen (EGL or OSMesa, as the VTK build offers).
"""

import os

import numpy as np

from energies.rotations import exp, log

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


def has_display():
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _pyvista():
    if not has_display():
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista

    pyvista.OFF_SCREEN = not has_display()
    return pyvista


def _surface(pv, mesh):
    """A pyvista surface of a triangle mesh (vertices and faces only, no metadata)."""
    return pv.PolyData.from_regular_faces(np.asarray(mesh.vertices), np.asarray(mesh.faces))


def _plotter(pv, off_screen, size):
    plotter = pv.Plotter(off_screen=off_screen, window_size=size)
    plotter.set_background("white")
    plotter.enable_anti_aliasing("ssaa")
    return plotter


def _add_parts(pv, plotter, parts, poses, show_ports=True):
    """Add one actor per part (and port arrows); returns ``{name: [actors]}``."""
    actors = {}
    for k, part in enumerate(parts):
        matrix = np.asarray(poses[part.name])
        colour = PALETTE[k % len(PALETTE)]
        actor = plotter.add_mesh(
            _surface(pv, part.mesh), color=colour, smooth_shading=False, specular=0.2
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
    return actors


def render(parts, poses, path, size=(1280, 960), title=None):
    """Write a PNG of the parts at ``poses`` ``{name: world_from_part}``."""
    pv = _pyvista()
    plotter = _plotter(pv, True, size)
    _add_parts(pv, plotter, parts, poses)
    if title:
        plotter.add_text(title, font_size=12, color="black")
    plotter.view_isometric()
    plotter.reset_camera()
    plotter.screenshot(str(path))
    plotter.close()


def along_path(path_of_poses, frames):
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


def animate(parts, path_of_poses, path, size=(800, 600), frames=48, title=None):
    """Write a GIF of the parts moving along a list of ``{name: world_from_part}``."""
    pv = _pyvista()
    plotter = _plotter(pv, True, size)
    actors = _add_parts(pv, plotter, parts, path_of_poses[-1], show_ports=False)
    if title:
        plotter.add_text(title, font_size=11, color="black")
    plotter.view_isometric()
    plotter.reset_camera()
    plotter.open_gif(str(path))
    steps = along_path(path_of_poses, frames)
    for poses in [*steps, *[steps[-1]] * 8]:
        for name, group in actors.items():
            for actor in group:
                actor.user_matrix = poses[name]
        plotter.write_frame()
    plotter.close()


def view(parts, poses, png_path):
    """An interactive window where there is a display; otherwise a PNG at ``png_path``."""
    if not has_display():
        render(parts, poses, png_path)
        return png_path
    pv = _pyvista()
    plotter = _plotter(pv, False, (1280, 960))
    _add_parts(pv, plotter, parts, poses)
    plotter.show()
    return None


def render_fit(part_mesh, target_mesh, before, after, implicit, path, size=(1600, 800)):
    """Two views, before and after a fit: the target in grey, the part coloured by distance."""
    pv = _pyvista()
    plotter = pv.Plotter(off_screen=True, window_size=size, shape=(1, 2))
    plotter.set_background("white")
    limit = None
    for column, (title, pose) in enumerate((("before", before), ("after", after))):
        plotter.subplot(0, column)
        moved = part_mesh.copy().apply_transform(pose)
        distance = np.abs(implicit.implicit(moved.vertices)[0])
        limit = limit or max(float(np.percentile(distance, 95)), 1e-12)
        plotter.add_mesh(_surface(pv, target_mesh), color="lightgrey", opacity=0.35)
        surface = _surface(pv, moved)
        surface["distance"] = distance
        plotter.add_mesh(
            surface,
            scalars="distance",
            cmap="viridis",
            clim=(0.0, limit),
            scalar_bar_args={"title": "distance", "color": "black"},
        )
        plotter.add_text(title, font_size=12, color="black")
        plotter.view_isometric()
    plotter.link_views()
    plotter.screenshot(str(path))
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


def render_trajectory(problem, trajectory, path, forces_path, size=(1280, 960)):
    """The path with force arrows and obstacles (PNG), and a plot of |f(t)| (PNG)."""
    pv = _pyvista()
    x, f = trajectory.x, trajectory.f
    extent = 1.5 * float(np.ptp(x, axis=0).max() or 1.0)
    plotter = _plotter(pv, True, size)
    _obstacles(pv, plotter, problem, extent)
    plotter.add_mesh(pv.lines_from_points(x).tube(radius=0.004 * extent), color="#4c72b0")
    every = max(1, len(x) // 30)
    magnitude = np.linalg.norm(f, axis=1)
    scale = 0.15 * extent / max(float(magnitude.max()), 1e-12)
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
    plotter.add_text(f"objective {trajectory.objective:.4f}", font_size=12, color="black")
    plotter.view_isometric()
    plotter.screenshot(str(path))
    plotter.close()
    graph = _plotter(pv, True, (1000, 560))
    t, inner = trajectory.t[1:-1], magnitude[1:-1]  # forces live at the interior samples
    span_t = float(np.ptp(trajectory.t)) or 1.0
    top = float(inner.max()) or 1.0
    curve = np.column_stack([t, inner * 0.5 * span_t / top, np.zeros_like(inner)])
    graph.add_mesh(pv.lines_from_points(curve), color="#dd8452", line_width=3)
    graph.show_grid(
        xtitle="t",
        ytitle="|f|",
        color="black",
        axes_ranges=[trajectory.t[0], trajectory.t[-1], 0.0, top, 0.0, 0.0],
    )
    graph.view_xy()
    graph.screenshot(str(forces_path))
    graph.close()


def animate_trajectory(problem, trajectory, path, size=(800, 600), frames=60):
    """A GIF of the particle in flight along its path."""
    pv = _pyvista()
    x = trajectory.x
    extent = 1.5 * float(np.ptp(x, axis=0).max() or 1.0)
    plotter = _plotter(pv, True, size)
    _obstacles(pv, plotter, problem, extent)
    plotter.add_mesh(pv.lines_from_points(x), color="#4c72b0", line_width=2)
    ball = plotter.add_mesh(pv.Sphere(radius=0.03 * extent), color="#55a868")
    plotter.view_isometric()
    plotter.open_gif(str(path))
    for index in np.linspace(0, len(x) - 1, frames).round().astype(int):
        ball.position = x[index]
        plotter.write_frame()
    plotter.close()
