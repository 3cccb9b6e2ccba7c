"""The disassembly order: which part leaves first, and along which straight direction.

A part may leave when its surface samples, swept along a direction for ``reach`` (its
explode distance), stay outside every other part still there by more than
``-tolerance`` (touching is fine, entering is not). Directions tried, in order: the
outward axes of its ports, +z, -z, +x, -x, +y, -y, then its principal axes both ways.
Round by round the first part (from the last in the file) that can leave does, along
its first free direction. A part that no straight direction frees may leave by a dog
leg: along one direction for a quarter, half, three quarters or all of its reach, then
along another. The reverse is the order of insertion. Parts that no way frees are
returned, never dropped.
"""

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from assembly.core.part import Part
from assembly.dynamics.motion.body import Body

WORLD_AXES = np.array(
    [[0, 0, 1], [0, 0, -1], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], dtype=float
)
SWEEP_STEP = 0.02  # of the median part size: the spacing of a sweep's positions


@dataclass(frozen=True)
class Removal:
    """Part ``part`` (its index) leaves along ``direction (3,)`` (world, unit), after
    first moving by ``waypoint (3,)`` (world) where no straight way is free."""

    part: int
    direction: np.ndarray
    waypoint: np.ndarray | None = None


def directions(part: Part, pose: npt.ArrayLike, body: Body) -> np.ndarray:
    """Unit directions ``(D, 3)`` (world) to try for a part at ``pose``, duplicates out."""
    rotation = np.asarray(pose)[:3, :3]
    ports = [rotation @ port.axis for port in part.ports.values()]
    principal = np.linalg.eigh(body.inertia)[1].T
    principal = rotation @ np.concatenate([principal, -principal]).T
    candidates = np.concatenate([np.reshape(ports, (-1, 3)), WORLD_AXES, principal.T])
    kept = []
    for d in candidates / np.linalg.norm(candidates, axis=1, keepdims=True):
        if all(d @ other < 0.999 for other in kept):
            kept.append(d)
    return np.array(kept)


def world_boxes(parts: Sequence[Part], poses: Mapping[str, npt.ArrayLike]) -> np.ndarray:
    """``(P, 2, 3)`` world bounding boxes of the parts at their poses."""
    out = np.empty((len(parts), 2, 3))
    for k, part in enumerate(parts):
        corners = np.array(np.meshgrid(*part.mesh.bounds.T, indexing="ij")).reshape(3, -1).T
        pose = np.asarray(poses[part.name])
        moved = corners @ pose[:3, :3].T + pose[:3, 3]
        out[k] = moved.min(axis=0), moved.max(axis=0)
    return out


def blocked(
    points: np.ndarray,
    others: Iterable[int],
    parts: Sequence[Part],
    poses: Mapping[str, npt.ArrayLike],
    boxes: np.ndarray,
    tolerance: float,
) -> bool:
    """Whether any of ``points (m, 3)`` (world) is inside one of the parts ``others``
    deeper than ``tolerance``."""
    low, high = points.min(axis=0), points.max(axis=0)
    for k in others:
        if np.any(boxes[k, 0] > high + tolerance) or np.any(boxes[k, 1] < low - tolerance):
            continue
        pose = np.asarray(poses[parts[k].name])
        inside = np.all(
            (points >= boxes[k, 0] - tolerance) & (points <= boxes[k, 1] + tolerance), 1
        )
        local = (points[inside] - pose[:3, 3]) @ pose[:3, :3]
        if local.size and parts[k].implicit.implicit(local)[0].min() < -tolerance:
            return True
    return False


def sweep(points: np.ndarray, direction: np.ndarray, reach: float, step: float) -> np.ndarray:
    """``points (K, 3)`` moved along ``direction`` by ``0, step, ..., reach``: ``(S K, 3)``."""
    count = int(np.ceil(reach / step)) + 1
    shifts = np.linspace(0.0, reach, count)
    return (points[None] + shifts[:, None, None] * direction).reshape(-1, 3)


def disassembly(
    parts: Sequence[Part],
    poses: Mapping[str, npt.ArrayLike],
    movable: Iterable[int],
    bodies: Mapping[int, Body],
    explode: float,
    tolerance: float,
) -> tuple[list[Removal], list[int]]:
    """``(removals, stuck)``: the order in which the ``movable`` parts (indices) leave,
    as ``Removal`` records, and the indices of those that none frees.

    ``bodies`` maps each movable index to its ``body.Body``; a part's reach is
    ``explode`` times its length scale.
    """
    boxes = world_boxes(parts, poses)
    step = SWEEP_STEP * float(np.median([part.size for part in parts]))
    remaining = list(movable)
    fixed = [k for k in range(len(parts)) if k not in set(movable)]
    removals = []
    while remaining:
        for k in reversed(remaining):
            pose = np.asarray(poses[parts[k].name])
            points = bodies[k].samples @ pose[:3, :3].T + pose[:3, 3]
            others = fixed + [j for j in remaining if j != k]
            reach = explode * bodies[k].length
            way = _way_out(points, directions(parts[k], pose, bodies[k]), reach, step, others,
                           (parts, poses, boxes, tolerance))  # fmt: skip
            if way is not None:
                removals.append(Removal(k, *way))
                remaining.remove(k)
                break
        else:
            return removals, remaining
    return removals, []


def _way_out(points, candidates, reach, step, others, scene):
    """``(direction, waypoint)``: a straight way out, or a dog-leg one (along a first
    direction until a second is free; ``waypoint`` the offset where it turns); ``None``."""
    for d in candidates:
        if not blocked(sweep(points, d, reach, step), others, *scene):
            return d, None
    for first in candidates:
        for fraction in (0.25, 0.5, 0.75, 1.0):
            leg = fraction * reach
            if blocked(sweep(points, first, leg, step), others, *scene):
                break
            turned = points + leg * first
            for second in candidates:
                if abs(second @ first) > 0.999:
                    continue
                if not blocked(sweep(turned, second, reach, step), others, *scene):
                    return second, leg * first
    return None
