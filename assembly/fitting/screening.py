"""A screen: the cheap first rounds of a fit's search, so that many targets can be
compared on a few samples before the best are fitted on; a fit goes on from a screen
as it would have from the start (``fit(..., screened=...)``)."""

from dataclasses import dataclass

import numpy as np
import trimesh

from assembly.fitting.measures import INLIER_DISTANCE, inlier_share
from assembly.fitting.normalized import Normalized
from assembly.fitting.polish import DEFAULT_LOSS
from assembly.fitting.search import SEARCH, SearchStart, begin, halve
from energies.implicit import MeshImplicit
from energies.tolerances import ROBUST_SCALE_FLOOR

SCREEN_ROUNDS = 2  # of ``SEARCH``, done by ``screen``


@dataclass
class Screened:
    """The first ``SCREEN_ROUNDS`` of a fit's search: ``poses (k, 4, 4)`` best first and
    ``points (m, 3)`` in the order the fit uses them, both in the fit's ``frame``
    (``Normalized``); ``inliers``, the share of the last round's samples within
    ``inlier_distance`` of the target at the best pose, and the pose iterations done."""

    poses: np.ndarray
    points: np.ndarray
    frame: Normalized
    inliers: float
    inlier_distance: float
    iterations: int
    candidates: int

    def start(self) -> SearchStart:
        """The rest of the search, from the screened poses."""
        return SearchStart(
            self.frame,
            self.points,
            self.poses,
            SEARCH[SCREEN_ROUNDS:],
            self.iterations,
            self.candidates,
        )


def screen(
    points: np.ndarray,
    target_mesh: trimesh.Trimesh,
    implicit: MeshImplicit,
    seed: int = 0,
    inlier_distance: float | None = None,
) -> Screened:
    """The cheap first part of ``fit(points, target_mesh)``: the candidate poses and the
    first ``SCREEN_ROUNDS`` rounds of the search, with its default loss, so that many
    targets can be compared on a few samples before the best are fitted on
    (``fit(..., screened=...)`` goes on from there, as a fit would have).

    Parameters
    ----------
    points : (n, 3) float, the part's samples (a scan), part frame
    target_mesh : the target, target frame
    implicit : the target's ``MeshImplicit``
    seed : as the fit's
    inlier_distance : a sample within this distance (target units) of the target is an
        inlier; default ``INLIER_DISTANCE`` of the target's bounding box diagonal
    """
    started = begin(np.asarray(points, dtype=float), target_mesh, seed)
    frame, points = started.frame, started.points
    if inlier_distance is None:
        inlier_distance = INLIER_DISTANCE * frame.size
    implicit = frame.implicit(implicit)
    poses, rms, _, _, iterations = halve(
        implicit,
        points,
        DEFAULT_LOSS,
        0.0,
        ROBUST_SCALE_FLOOR,
        None,
        started.poses,
        [[p] for p in started.poses],
        SEARCH[:SCREEN_ROUNDS],
    )
    order = np.argsort(rms, kind="stable")
    best, count = poses[order[0]], SEARCH[SCREEN_ROUNDS - 1][1]
    distances = (
        frame.size * implicit.side_implicit(points[:count] @ best[:3, :3].T + best[:3, 3])[0]
    )
    return Screened(
        poses[order],
        points,
        frame,
        inlier_share(distances, inlier_distance),
        float(inlier_distance),
        iterations,
        started.candidates,
    )
