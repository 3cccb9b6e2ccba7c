"""The last refinement of a part fitted into a scan: the scan's points onto the part.

A part's samples driven onto a scan count every face of the part, the back faces and
bores a scanner never saw among them, against the scan's nearest points (a neck, a
floor): a fitted flange's face lands millimetres and degrees off. The scan's points
driven onto the part count only what was seen, but a global search that way lands
wrong where the scan holds more than the part. So the search goes part onto scan, and
this refinement then polishes the scan's points near the placed part (within
``SEEN_BAND`` inlier distances of its surface) onto the part's mesh
(``polish.polish_many``, the fit's loss), in the target's units.
``scripts/bench_site_fit.py`` measures both.

The precision (``assembly.fitting.precision``) is that of the scan's points on the part,
turned into the increments of the part's pose in the target's frame.
"""

from dataclasses import dataclass

import numpy as np
import trimesh

from assembly.core.part import implicit_of
from assembly.fitting.normalized import Normalized
from assembly.fitting.polish import polish_many
from assembly.fitting.precision import Precision, settle
from energies.tolerances import FIT_STEP_TOLERANCE, ROBUST_SCALE_FLOOR

SEEN_BAND = 3.0  # inlier distances from the placed part: the scan points refined on it
SEEN_ITERATIONS = 200  # of the refinement, at most


@dataclass(frozen=True)
class Seen:
    """The refined ``world_from_part (4, 4)``, whether its step rule stopped it (or it
    settled up to a symmetry), the iterations, and the precision (in the part's pose
    increments, target frame and units)."""

    world_from_part: np.ndarray
    converged: bool
    iterations: int
    precision: Precision


def refine_seen(
    part: trimesh.Trimesh,
    scan: np.ndarray,
    world_from_part: np.ndarray,
    inlier_distance: float,
    loss: str | None,
    trim: float,
    deadline: float | None = None,
) -> Seen | None:
    """The scan's points near the part at ``world_from_part (4, 4)`` polished onto
    ``part`` (its own frame); ``None`` where fewer than seven points are near.

    The polish, the stopping rule and the precision run in a frame where the near
    points are centred and the part's diagonal is one, as a fit's do (so that the
    step tolerance is in part diagonals, and a rotation's lever is the part's size,
    not the scan's distance from its origin); the precision is then turned into the
    increments of ``world_from_part``.
    """
    implicit = implicit_of(part)
    part_from_world = np.linalg.inv(world_from_part)
    local = scan @ part_from_world[:3, :3].T + part_from_world[:3, 3]
    near = np.abs(implicit.side_implicit(local)[0]) <= SEEN_BAND * inlier_distance
    if near.sum() <= 6:
        return None
    frame = Normalized.of(scan[near], part.vertices)
    points, scaled = frame.part(scan[near]), frame.implicit(implicit)
    polished = polish_many(
        scaled, points, frame.local(part_from_world)[None], SEEN_ITERATIONS, loss, trim,
        ROBUST_SCALE_FLOOR, FIT_STEP_TOLERANCE, deadline,
    )  # fmt: skip
    pose, known, steps = settle(
        scaled, points, polished.path[-1, 0], loss, trim, ROBUST_SCALE_FLOOR, FIT_STEP_TOLERANCE
    )
    converged = bool(polished.converged[0]) or (
        len(known.free) > 0 and known.settled(FIT_STEP_TOLERANCE)
    )
    found = frame.world(pose)  # part from world
    known = known.changed(frame.increments(pose), frame.size)
    result = np.linalg.inv(found)
    return Seen(
        result, converged, int(polished.iterations[0]) + steps, _inverted(known, result, found)
    )


def _inverted(known: Precision, world_from_part: np.ndarray, part_from_world: np.ndarray):
    """``known`` of the increments of ``part_from_world`` (translation, rotation, in the
    part's frame) as those of its inverse ``world_from_part`` (in the target's frame):
    ``dw_P = -R_P dw_Q`` and ``dt_P = -R_P dt_Q - R_P [t_Q]x dw_Q``."""
    rotation = world_from_part[:3, :3]
    change = np.zeros((6, 6))
    change[:3, :3] = -rotation
    change[:3, 3:] = -rotation @ np.cross(np.eye(3), part_from_world[:3, 3])
    change[3:, 3:] = -rotation
    return known.changed(change, 1.0)
