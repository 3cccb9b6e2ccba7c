"""The motion of a whole assembly: parts flown into place one after another.

The free parts are inserted in the reverse of a disassembly order (``order``). Each
starts at rest ``explode`` times its length scale away along the direction it left by
(beyond its dog leg, where it needed one), or at its pose in the spec's rough layout
(``layout``), and ends at rest at its solved pose. Its first path runs straight in, or
through the corner of its dog leg, and from a layout pose through the exploded pose
first; a path with corners has twice the samples. Its path is solved against the
parts already in place (the fixed ones, then those inserted before it), as one
``MeshImplicit`` of their union at their final poses. Part ``k`` of the order moves in
the time slot ``[k T, (k + 1) T]`` (``T`` = ``duration``), waiting at its start before
and resting in place after. The clearance is checked again on a grid ``FINE`` times
finer than the samples (poses interpolated: translation linearly, rotation on SO(3)).
"""

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import trimesh
from scipy.spatial.transform import Rotation, Slerp

from assembly.core.part import Part
from assembly.core.status import Status
from assembly.dynamics.motion.body import Body, body_of
from assembly.dynamics.motion.order import disassembly
from assembly.dynamics.motion.path import Path, PathProblem, Solved, eased, solve_path
from energies.implicit import MeshImplicit
from energies.tolerances import CONTACT_DEPTH

FINE = 10  # the check grid's refinement of the samples


@dataclass
class Flight:
    """One part's motion: its ``order`` (0 first), ``direction`` of approach (world),
    ``start`` and ``end`` poses, the solved ``path`` (``path.Solved``), the smallest
    clearance on the fine grid and on the straight interpolation's, seconds, status."""

    part: str
    order: int
    direction: np.ndarray
    start: np.ndarray
    end: np.ndarray
    solved: Solved
    clearance: float
    straight_clearance: float
    seconds: float
    status: Status


@dataclass
class Motion:
    """The flights in insertion order, the names of the parts no way frees, the time
    slot of a flight and the bodies (mass properties) by part name."""

    flights: list[Flight]
    stuck: list[str]
    duration: float
    samples: int
    bodies: dict[str, Body] = field(default_factory=dict)


def union_implicit(
    parts: Sequence[Part], poses: Mapping[str, npt.ArrayLike]
) -> MeshImplicit | None:
    """The signed distance of the union of parts at their poses (world frame), or None."""
    if not parts:
        return None
    meshes = []
    for part in parts:
        mesh = part.mesh.copy()
        mesh.apply_transform(np.asarray(poses[part.name]))
        meshes.append(mesh)
    return MeshImplicit(trimesh.util.concatenate(meshes))


def fine_poses(path: Path, refinement: int = FINE) -> tuple[np.ndarray, np.ndarray]:
    """Poses ``(R (m, 3, 3), t (m, 3))`` at ``refinement`` times the samples of a path."""
    n = len(path.translations)
    times = np.linspace(0.0, n - 1.0, refinement * (n - 1) + 1)
    turn = Slerp(np.arange(n), Rotation.from_matrix(path.rotations))
    translations = np.column_stack(
        [np.interp(times, np.arange(n), path.translations[:, k]) for k in range(3)]
    )
    return turn(times).as_matrix(), translations


def smallest_clearance(
    body: Body,
    obstacles: MeshImplicit | None,
    rotations: np.ndarray,
    translations: np.ndarray,
    floor: float | None = None,
) -> float:
    """The least signed distance of a body's surface samples at poses to the obstacles,
    and their least height over the floor where there is one."""
    points = np.einsum("mab,kb->mka", rotations, body.samples) + translations[:, None, :]
    points = points.reshape(-1, 3)
    least = float("inf") if obstacles is None else float(obstacles.implicit(points)[0].min())
    return least if floor is None else min(least, float(points[:, 2].min() - floor))


def _start(end, removal, reach, layout):
    """The start pose of a flight and the poses its first path passes through on the way
    in: from the rough layout, the exploded pose; on a dog leg, its corner."""
    exploded = end.copy()
    exploded[:3, 3] += reach * removal.direction
    corners = []
    if removal.waypoint is not None:
        corner = end.copy()
        corner[:3, 3] += removal.waypoint
        exploded[:3, 3] += removal.waypoint
        corners.append(corner)
    if layout is None:
        return exploded, corners
    return np.asarray(layout, dtype=float), [exploded, *corners]


def _through(problem, corners):
    """A first path from the start through ``corners`` (4x4 each) to the end, the samples
    shared among the legs, at rest at every corner."""
    stops = [problem.start, *corners, problem.end]
    legs = len(stops) - 1
    bounds = np.linspace(0, problem.n - 1, legs + 1).round().astype(int)
    rotations = np.empty((problem.n, 3, 3))
    translations = np.empty((problem.n, 3))
    for k in range(legs):
        count = bounds[k + 1] - bounds[k] + 1
        leg = eased(stops[k], stops[k + 1], max(count, 5))
        picks = np.linspace(0, len(leg[1]) - 1, count).round().astype(int)
        rotations[bounds[k] : bounds[k + 1] + 1] = leg[0][picks]
        translations[bounds[k] : bounds[k + 1] + 1] = leg[1][picks]
    return problem.path(rotations, translations)


def plan(
    parts: Sequence[Part],
    poses: Mapping[str, npt.ArrayLike],
    fixed: Sequence[bool] | np.ndarray,
    explode: float = 2.0,
    layout: Mapping[str, npt.ArrayLike] | None = None,
    duration: float = 2.0,
    samples: int = 31,
    margin: float = 0.0,
    floor: float | None = None,
    deadline: float | None = None,
    on_flight: Callable[[Flight, int], None] | None = None,
) -> Motion:
    """The ``Motion`` of the free parts of an assembly into ``poses`` ``{name: (4, 4)}``.

    ``fixed (P,)`` bool marks the parts in place from the start; ``layout`` (``{name:
    (4, 4)}`` or None) the rough poses to start from instead of exploded ones; ``floor``
    a height (world z) that every path keeps above. Past ``deadline``
    (``time.perf_counter``) each path stops improving: a flight not planned by then
    keeps its first path, with status ``not_converged`` (or ``collides``).
    ``on_flight(flight, total)``, where given, is called as each flight is planned.
    """
    movable = [k for k in range(len(parts)) if not fixed[k]]
    bodies = {k: body_of(parts[k].mesh) for k in movable}
    tolerance = CONTACT_DEPTH * float(np.median([part.size for part in parts]))
    removals, stuck = disassembly(parts, poses, movable, bodies, explode, tolerance)
    in_place = [parts[k] for k in range(len(parts)) if fixed[k]]
    flights = []
    for order, removal in enumerate(reversed(removals)):
        began = time.perf_counter()
        part, body = parts[removal.part], bodies[removal.part]
        end = np.asarray(poses[part.name], dtype=float)
        start, corners = _start(
            end, removal, explode * body.length, None if layout is None else layout[part.name]
        )
        obstacles = union_implicit(in_place, poses)
        count = samples if not corners else 2 * samples - 1  # a bent way: twice as fine
        problem = PathProblem(body, start, end, duration, count, obstacles, margin, floor)
        straight = problem.straight()
        first = _through(problem, corners) if corners else straight
        solved = solve_path(problem, first, deadline=deadline)
        clearance = smallest_clearance(body, obstacles, *fine_poses(solved.path), floor)
        straight_clearance = smallest_clearance(body, obstacles, *fine_poses(straight), floor)
        status = Status.CONVERGED if solved.converged else Status.NOT_CONVERGED
        if clearance < margin - tolerance:
            status = Status.COLLIDES
        flights.append(
            Flight(
                part.name,
                order,
                -removal.direction,
                start,
                end,
                solved,
                clearance,
                straight_clearance,
                time.perf_counter() - began,
                status,
            )
        )
        in_place.append(part)
        if on_flight is not None:
            on_flight(flights[-1], len(removals))
    return Motion(
        flights,
        [parts[k].name for k in stuck],
        duration,
        samples,
        {parts[k].name: bodies[k] for k in movable},
    )
