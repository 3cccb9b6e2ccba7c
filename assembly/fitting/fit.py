"""Mesh fitting: a part mesh placed onto a target mesh by the ``fit`` energy.

Samples of the part (area-weighted, trimesh) are driven onto the target's implicit
surface (its signed distance, one ``igl.AABB``) by the solvers, in a frame where the
target's diagonal is one (``assembly.fitting.normalized``). The result does not
depend on the starting pose:

1. candidate rotations, from the principal axes of both surfaces and a uniform sample,
   each placed by the translation that lays the part's samples best onto the target
   (``assembly.fitting.candidates``);
2. rounds of successive halving polish them into a few distinct poses, and look
   around those that tie nearly (``assembly.fitting.search``); the lowest trimmed RMS
   wins;
3. the winner is refined on all samples, by ``newton`` or by another method of
   ``assembly.solvers`` (``assembly.fitting.refinement``).

A fit that leaves fewer than ``MIN_INLIERS`` of its samples near the target searches
again from other random rotations (``POOR_FIT_RETRIES`` times at most) and keeps the
fit with the most inliers.

Outliers are handled by iteratively reweighted least squares with a robust loss of
``energies.losses`` (scale from the data) or by trimming the worst fraction
(``assembly.fitting.polish``). Where several distinct poses fit equally well (a
symmetric part) the result says so and lists them.
"""

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import trimesh

from assembly.core.status import Status, past
from assembly.fitting.measures import INLIER_DISTANCE, inlier_share, pose_error, trimmed_rms
from assembly.fitting.polish import DEFAULT_LOSS
from assembly.fitting.precision import settle, symmetry_of
from assembly.fitting.refinement import REFINE_ITERATIONS, refine, step_tolerance
from assembly.fitting.screening import Screened
from assembly.fitting.search import (
    LOOK_AROUND,
    LOOK_AROUND_PASSES,
    RIVALS,
    SEARCH,
    SearchStart,
    begin,
    equally_good,
    search,
)
from assembly.fitting.seen import refine_seen
from assembly.solvers import time_limit
from energies.implicit import MeshImplicit, PointsImplicit
from energies.losses import LOSSES
from energies.tolerances import EQUALLY_GOOD_SLACK, ROBUST_SCALE_FLOOR

# the fit, and for its callers the budgets of its search and refinement and pose_error
__all__ = [
    "DEFAULT_SAMPLES",
    "LOOK_AROUND",
    "LOOK_AROUND_PASSES",
    "MIN_INLIERS",
    "POOR_FIT_RETRIES",
    "REFINE_ITERATIONS",
    "RIVALS",
    "SEARCH",
    "FitResult",
    "fit",
    "pose_error",
]

DEFAULT_SAMPLES = 10_000
MIN_INLIERS = 0.5
POOR_FIT_RETRIES = 2


@dataclass
class FitResult:
    """A fit: ``world_from_part (4, 4)`` maps part coordinates into the target's frame."""

    world_from_part: np.ndarray
    rms: float  # root mean square distance of the samples to the target, target units
    trimmed_rms: float  # the same over the nearest 80% of the samples
    iterations: int  # pose iterations done: of every candidate searched, and the refinement
    seconds: float
    samples: int
    status: Status  # converged, not_converged or poor_fit (see ``fit``)
    inliers: float  # share of the samples within ``inlier_distance`` of the target
    inlier_distance: float
    ambiguous: bool = False
    alternatives: list = field(default_factory=list)  # (world_from_part, rms) of equal fits
    path: list = field(default_factory=list)  # poses from the chosen start to the result
    candidates: int = 0
    time_limited: bool = False  # it stopped at its time limit
    noise: float = 0.0  # the weighted rms of the inliers' distances, target units
    # (6, 6) of the pose's increment (translation in target units, rotation in radians,
    # target frame), in the directions the data fix (``assembly.fitting.precision``)
    covariance: np.ndarray = field(default_factory=lambda: np.zeros((6, 6)))
    free: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))  # unit directions
    # the data leave the pose (a spin about a round part's axis), same increments
    symmetry: str | None = None  # "spin about (x, y, z)", "N equal poses", or none


def fit(
    part_mesh: trimesh.Trimesh | np.ndarray,
    target_mesh: trimesh.Trimesh | np.ndarray,
    samples: int = DEFAULT_SAMPLES,
    method: str = "newton",
    loss: str | None = DEFAULT_LOSS,
    trim: float = 0.0,
    seed: int = 0,
    implicit: MeshImplicit | PointsImplicit | None = None,
    inlier_distance: float | None = None,
    min_inliers: float = MIN_INLIERS,
    retries: int = POOR_FIT_RETRIES,
    screened: Screened | None = None,
    max_seconds: float | None = None,
    deadline: float | None = None,
    on_stage: Callable[[str], None] | None = None,
) -> FitResult:
    """Fit ``part_mesh`` onto ``target_mesh``; see the module docstring.

    Parameters
    ----------
    part_mesh : trimesh.Trimesh, or ``(n, 3)`` points (a scan), in the part's frame
    target_mesh : trimesh.Trimesh, or ``(n, 3)`` points (then ``implicit`` may be their
        ``PointsImplicit`` with normals; method ``newton`` only), in the target's
        frame; neither is modified
    samples : number of area-weighted samples of a part mesh for the final refinement
        (points are used as given)
    method : a least-squares method of ``assembly.solvers`` (without hard constraints)
    loss : ``None``, ``"truncated"``, ``"huber"`` or ``"cauchy"``; its scale comes from
        the data
    trim : fraction of the worst samples to ignore in each reweighting (0 to 0.5)
    seed : of the part's samples, their order and the candidate rotations
    implicit : the target's ``MeshImplicit`` (or ``PointsImplicit``) where one is built
    inlier_distance : a sample within this distance of the target (target units) is an
        inlier; default ``INLIER_DISTANCE`` of the target's bounding box diagonal
    min_inliers : below this share of inliers the status is ``poor_fit``
    retries : a poor fit searches again from other random rotations (``seed + 1``, ...)
        this many times at most; the fit with the most inliers is returned, with the
        iterations and seconds of all searches
    screened : the ``screen`` of these points onto this target (with this ``seed`` and
        the default ``loss`` and ``trim``), whose rounds the search then skips; its
        path starts at the screened poses
    on_stage : where given, told each stage (a line) as it ends: the search, the
        refinement, a retry
    max_seconds : past this time (or the ``time.perf_counter`` ``deadline``) the search
        and the refinement stop where they are and no retry begins; the result has
        ``time_limited`` set where that cut its work short, and is then
        ``not_converged`` at best. Default: none, or
        ``GLOBAL_SECONDS`` for a global nlopt ``method``.

    The status is ``poor_fit`` below ``min_inliers``, else ``converged`` where the
    refinement stopped by its rule (a step below ``FIT_STEP_TOLERANCE``, or
    ``CLOUD_STEP_TOLERANCE`` of a point-cloud target's spacing; for another method, a
    stationary point or no progress), or where the data leave the pose a freedom (a
    spin about a round part's axis) and the Gauss-Newton step in the others is below
    that step (``assembly.fitting.precision``), else ``not_converged``. The result
    gives the noise, the pose's covariance and its ``symmetry``: the freedoms left, or
    the count of equally good poses of a part with a discrete symmetry.
    """
    _check_options(target_mesh, method, loss, trim, min_inliers)
    began = time.perf_counter()
    if deadline is None:
        seconds = time_limit(method, max_seconds)
        deadline = None if seconds is None else began + seconds
    if implicit is None:
        cloud_target = isinstance(target_mesh, np.ndarray)
        implicit = PointsImplicit(target_mesh) if cloud_target else MeshImplicit(target_mesh)
    start = _begin(part_mesh, target_mesh, samples, seed) if screened is None else screened.start()
    if inlier_distance is None:
        inlier_distance = INLIER_DISTANCE * start.frame.size
    if not inlier_distance > 0:
        raise ValueError(f"inlier_distance is a positive length, got {inlier_distance}")
    inputs = _Inputs(
        target_mesh,
        method,
        loss,
        trim,
        implicit,
        float(inlier_distance),
        min_inliers,
        deadline,
        on_stage or _untold,
    )
    attempts = []
    while True:
        result, late = inputs.attempt(start)
        attempts.append(result)
        again = result.status is Status.POOR_FIT and len(attempts) <= retries
        if not again or late:
            break
        inputs.tell(f"a poor fit ({result.inliers:.0%} inliers): searching again")
        start = _begin(part_mesh, target_mesh, samples, seed + len(attempts))
    best = max(attempts, key=lambda attempt: attempt.inliers)  # the first of the most
    iterations = sum(attempt.iterations for attempt in attempts)
    if isinstance(part_mesh, trimesh.Trimesh) and isinstance(target_mesh, np.ndarray):
        best, refined = _seen_side(best, part_mesh, target_mesh, inputs, samples, seed)
        iterations += refined
    return replace(
        best,
        iterations=iterations,
        seconds=time.perf_counter() - began,
        time_limited=best.time_limited or (again and late),  # no retry begun
    )


def _seen_side(result, part, scan, inputs, samples, seed):
    """``result`` refined by the scan's points onto the part (``assembly.fitting.seen``),
    its measures taken again at the refined pose (as it was where too few points are
    near the part), and the iterations of that refinement."""
    seen = refine_seen(
        part, scan, result.world_from_part, result.inlier_distance, inputs.loss,
        inputs.trim, inputs.deadline,
    )  # fmt: skip
    if seen is None:
        return result, 0
    drawn = part.sample(int(samples), seed=np.random.default_rng(seed))
    pose = seen.world_from_part
    distances = inputs.implicit.side_implicit(drawn @ pose[:3, :3].T + pose[:3, 3])[0]
    inliers = inlier_share(distances, inputs.inlier_distance)
    if inliers < inputs.min_inliers:
        status = Status.POOR_FIT
    else:
        status = Status.CONVERGED if seen.converged else Status.NOT_CONVERGED
    symmetry = symmetry_of(seen.precision.free)
    if symmetry is None and len(result.alternatives) > 1:
        symmetry = f"{len(result.alternatives)} equal poses"
    return replace(
        result,
        world_from_part=pose,
        rms=float(np.sqrt(np.mean(distances**2))),
        trimmed_rms=float(trimmed_rms(distances[None])[0]),
        status=status,
        inliers=inliers,
        path=[*result.path, pose],
        noise=seen.precision.noise,
        covariance=seen.precision.covariance,
        free=seen.precision.free,
        symmetry=symmetry,
        time_limited=result.time_limited or (past(inputs.deadline) and not seen.converged),
    ), seen.iterations


def _untold(line: str) -> None:
    """Where no one asks for a fit's stages."""


def _check_options(target_mesh, method, loss, trim, min_inliers):
    """Refuse options that no fit takes, by ``ValueError``."""
    if not 0.0 <= trim < 0.5:
        raise ValueError(f"trim is a fraction below one half, got {trim}")
    if loss is not None and loss not in LOSSES:
        raise ValueError(f"unknown loss {loss!r}; known: {', '.join(LOSSES)}")
    if not 0.0 <= min_inliers <= 1.0:
        raise ValueError(f"min_inliers is a share from 0 to 1, got {min_inliers}")
    if isinstance(target_mesh, np.ndarray) and method != "newton":
        raise ValueError(f"a point-cloud target takes method 'newton' only, not {method!r}")


def _begin(part, target, samples, seed):
    """The ``SearchStart`` of a whole search: from the points of a scan, or from
    ``samples`` of a part mesh drawn with ``seed``."""
    if isinstance(part, np.ndarray):
        given = np.asarray(part, dtype=float)
    else:
        given = part.sample(int(samples), seed=np.random.default_rng(seed))
    return begin(given, target, seed)


@dataclass(frozen=True)
class _Inputs:
    """A fit's checked inputs, which every attempt shares (see ``fit``)."""

    target: trimesh.Trimesh | np.ndarray
    method: str
    loss: str | None
    trim: float
    implicit: MeshImplicit | PointsImplicit
    inlier_distance: float
    min_inliers: float
    deadline: float | None
    tell: Callable[[str], None]

    def attempt(self, start: SearchStart) -> tuple[FitResult, bool]:
        """One search and refinement from ``start``: its result, as if no retry
        followed, and whether the deadline has passed since."""
        began = time.perf_counter()
        frame, points = start.frame, start.points
        implicit = frame.implicit(self.implicit)
        searched = search(
            implicit,
            points,
            start.poses,
            self.loss,
            self.trim,
            ROBUST_SCALE_FLOOR,
            start.rounds,
            self.deadline,
        )
        self.tell(f"searched {len(start.poses)} starting poses")
        refined = refine(
            implicit,
            points,
            searched.poses[0],
            self.target,
            frame,
            self.method,
            self.loss,
            self.trim,
            ROBUST_SCALE_FLOOR,
            self.deadline,
        )
        self.tell(f"refined on {len(points)} samples")
        tolerance = step_tolerance(implicit, self.target)
        pose, known, settling = settle(
            implicit, points, refined.pose, self.loss, self.trim, ROBUST_SCALE_FLOOR, tolerance
        )
        if settling:
            moved = implicit.side_implicit(points @ pose[:3, :3].T + pose[:3, 3])[0]
            refined = refined._replace(pose=pose, distances=moved[None])
        distances = frame.size * refined.distances
        inliers = inlier_share(distances, self.inlier_distance)
        late = past(self.deadline)
        # up to a symmetry, the stopping rule holds where the step is nil in the rest
        symmetric = len(known.free) > 0 and known.settled(tolerance)
        settled_any = refined.converged or symmetric
        if inliers < self.min_inliers:
            status = Status.POOR_FIT
        else:
            status = Status.CONVERGED if settled_any else Status.NOT_CONVERGED
        alternatives = [
            (frame.world(pose), frame.size * value)
            for pose, value in equally_good(searched.candidates, EQUALLY_GOOD_SLACK)
        ]
        symmetry = symmetry_of(known.free)
        if symmetry is None and len(alternatives) > 1:
            symmetry = f"{len(alternatives)} equal poses"
        world = known.changed(frame.increments(refined.pose), frame.size)
        result = FitResult(
            world_from_part=frame.world(refined.pose),
            rms=float(np.sqrt(np.mean(distances**2))),
            trimmed_rms=float(trimmed_rms(distances)[0]),
            iterations=start.iterations + searched.iterations + refined.iterations + settling,
            seconds=time.perf_counter() - began,
            samples=len(points),
            status=status,
            inliers=inliers,
            inlier_distance=self.inlier_distance,
            ambiguous=len(alternatives) > 1,
            alternatives=alternatives if len(alternatives) > 1 else [],
            path=list(frame.world(np.array(searched.path + refined.path))),
            candidates=start.candidates,
            # a refinement that stopped by its rule began in time, after the whole search
            time_limited=late and not settled_any,
            noise=world.noise,
            covariance=world.covariance,
            free=world.free,
            symmetry=symmetry,
        )
        return result, late
