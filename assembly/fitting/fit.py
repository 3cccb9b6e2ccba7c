"""Mesh fitting: a part mesh placed onto a target mesh by the ``fit`` energy.

Samples of the part (area-weighted, trimesh) are driven onto the target's implicit
surface (its signed distance, one ``igl.AABB``) by the solvers. The result does not
depend on the starting pose:

1. the principal axes of both surfaces give the four proper sign flips of the axes;
   with a uniform sample of rotations they make the candidate rotations, each placed
   by the translation that lays 300 samples best onto the target's surface (an FFT
   correlation on a coarse grid, ``assembly.fitting.overlap``; a partial scan's centroid is
   not the target's);
2. rounds of successive halving polish all candidates on 81 samples, then the best 12
   distinct poses on 100, the best 6 of those on 300 and the best 3 on 1,000, each
   round by a Levenberg-Marquardt vectorized over poses. Where distinct poses tie
   nearly, the search turns each of the best three by 12 degrees in 12 directions and
   halves again, while that finds better poses; the lowest trimmed RMS wins;
3. the winner is refined on all samples (a query costs 1 to 2 microseconds a point) until
   its step is below ``FIT_STEP_TOLERANCE``, at most ``REFINE_ITERATIONS`` iterations; for
   another method, on up to 10,000 samples and then by that method on all of them.

A fit that leaves fewer than ``MIN_INLIERS`` of its samples near the target searches
again from other random rotations (``POOR_FIT_RETRIES`` times at most) and keeps the
fit with the most inliers.

Outliers are handled by iteratively reweighted least squares with a robust loss of
``energies.losses`` (scale from the data) or by trimming the worst fraction. Where
several distinct poses fit equally well (a symmetric part) the result says so and
lists them.
"""

import time
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation

from assembly.core.part import Part
from assembly.core.problem import Problem
from assembly.fitting.overlap import OverlapGrid
from assembly.solvers import solve, time_limit
from assembly.solvers.batched import solve_poses
from assembly.solvers.result import Termination
from energies.implicit import MeshImplicit, PointsImplicit
from energies.losses import LOSSES, robust_scale
from energies.rotations import exp, log
from energies.terms import PointOnSurface
from energies.tolerances import (
    CLOUD_STEP_TOLERANCE,
    EQUALLY_GOOD_SLACK,
    FIT_STEP_TOLERANCE,
    LEAST_SECONDS,
    ROBUST_SCALE_FLOOR,
    STAGE_STILL_DEG,
    STAGE_STILL_SHIFT,
)

# scales, in noise deviations: 95% efficiency for Huber and Cauchy; truncation at 3.5
# deviations drops 0.05% of Gaussian residuals, so it is as efficient as least squares
TUNING = {"huber": 1.345, "cauchy": 2.385, "truncated": 3.5}
DEFAULT_SAMPLES = 10_000
RANDOM_ROTATIONS = 120
OVERLAP_SAMPLES = 300  # points that place each candidate rotation (``assembly.fitting.overlap``)
TARGET_SAMPLES = 20_000  # of the target surface, for the overlap grid
# successive halving of the candidates: (poses kept (None: all), samples, iterations) per round
SEARCH = ((None, 81, 3), (12, 100, 8), (6, 300, 8), (3, 1000, 5))
# around each of the best RIVALS nearly equal poses: 13 starts each, then halving again;
# repeated while a pass lowers the best trimmed rms by more than LOOK_AROUND_GAIN
LOOK_AROUND = ((None, 100, 10), (6, 300, 8), (3, 1000, 5))
LOOK_AROUND_DEG = 12.0
LOOK_AROUND_PASSES = 3
LOOK_AROUND_GAIN = 0.01
RIVALS = 3
MEDIUM_SAMPLES = 10_000  # another method than newton refines on this many
REFINE_ITERATIONS = 12  # at most, on all samples, from the search's optimum
INLIER_DISTANCE = 0.01  # of the target's bounding box diagonal
MIN_INLIERS = 0.5
POOR_FIT_RETRIES = 2
DISTINCT_DEG = 5.0
SAME_DEG = 0.5  # polished poses closer than this are one: a round keeps only the best
EQUALLY_GOOD = 1.25  # rms ratio within which two distinct poses count as equally good
STOPPED_BY_RULE = (Termination.CONVERGED, Termination.STATIONARY, Termination.SMALL_STEP)


@dataclass
class FitResult:
    """A fit: ``world_from_part (4, 4)`` maps part coordinates into the target's frame."""

    world_from_part: np.ndarray
    rms: float  # root mean square distance of the samples to the target, target units
    trimmed_rms: float  # the same over the nearest 80% of the samples
    iterations: int  # pose iterations done: of every candidate searched, and the refinement
    seconds: float
    samples: int
    status: str  # "converged", "not_converged" or "poor_fit" (see ``fit``)
    inliers: float  # share of the samples within ``inlier_distance`` of the target
    inlier_distance: float
    ambiguous: bool = False
    alternatives: list = field(default_factory=list)  # (world_from_part, rms) of equal fits
    path: list = field(default_factory=list)  # poses from the chosen start to the result
    candidates: int = 0
    time_limited: bool = False  # it stopped at its time limit


def surface_frame(surface, count, seed):
    """Centroid ``(3,)`` and principal axes ``(3, 3)`` (columns) of a mesh or point set."""
    points = _samples(surface, count, seed)
    centroid = points.mean(axis=0)
    _, vectors = np.linalg.eigh(np.cov((points - centroid).T))
    vectors = vectors[:, ::-1]
    if np.linalg.det(vectors) < 0:
        vectors[:, 2] *= -1
    return centroid, vectors


def _samples(surface, count, seed):
    """``count`` area-weighted samples of a mesh, or (at most ``count`` of) given points."""
    if isinstance(surface, np.ndarray):
        return (
            surface
            if len(surface) <= count
            else surface[np.random.default_rng(seed).choice(len(surface), count, replace=False)]
        )
    return surface.sample(int(count), seed=np.random.default_rng(seed))


def candidate_poses(part, target, points, seed):
    """``(K, 4, 4)`` starting poses: principal-axis flips and uniformly sampled rotations.

    Each rotation is placed by the translation that lays ``points (m, 3)`` (the part's
    samples) best onto the target's surface (``assembly.fitting.overlap``); where none of them
    comes near the surface (a part far larger than the target), by the centroids.
    """
    part_centre, part_axes = surface_frame(part, 4000, seed)
    target_centre, target_axes = surface_frame(target, 4000, seed + 1)
    flips = [np.diag(d) for d in ([1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1])]
    rotations = [target_axes @ f @ part_axes.T for f in flips]
    rotations += list(Rotation.random(RANDOM_ROTATIONS, random_state=seed).as_matrix())
    rotations = np.array(rotations)
    grid = OverlapGrid(_samples(target, TARGET_SAMPLES, seed + 2))
    poses = np.tile(np.eye(4), (len(rotations), 1, 1))
    poses[:, :3, :3] = rotations
    translations, overlap = grid.translations(points[:OVERLAP_SAMPLES], rotations)
    centred = target_centre - rotations @ part_centre
    poses[:, :3, 3] = np.where(overlap[:, None] > 0, translations, centred)
    return poses


def trimmed_rms(distances, keep=0.8):
    """RMS of the smallest ``keep`` fraction of distances, per row of ``(K, m)``."""
    count = max(1, int(keep * distances.shape[-1]))
    part = np.sort(np.abs(distances), axis=-1)[..., :count]
    return np.sqrt(np.mean(part**2, axis=-1))


def rotation_angle_deg(a, b):
    return float(np.degrees(np.linalg.norm(log(a[:3, :3] @ b[:3, :3].T))))


def robust_weights(distances, loss, trim, floor):
    """IRLS weights ``(K, m)`` of the distances of ``K`` poses, each scaled from its own data."""
    weights = np.ones_like(distances)
    if loss is not None:
        scale = TUNING[loss] * robust_scale(distances, floor / TUNING[loss])
        weights = LOSSES[loss](distances**2, scale[:, None])[1]
    if trim > 0:
        cut = np.quantile(np.abs(distances), 1.0 - trim, axis=1)
        weights = np.where(np.abs(distances) <= cut[:, None], weights, 0.0)
    return weights / distances.shape[1]


def polish_many(
    implicit,
    points,
    poses,
    iterations,
    loss=None,
    trim=0.0,
    floor=0.0,
    tolerance=FIT_STEP_TOLERANCE,
    deadline=None,
):
    """Levenberg-Marquardt on the fit energy of ``K`` poses at once (``solve_poses``).

    The residual of a sample is the target's signed distance at ``x = R p + t``, its
    Jacobian ``[g, (R p) x g]`` by the increment convention of ``energies.rotations``;
    the weights are those of the robust loss or trimming. A pose stops once its step is
    below ``tolerance`` (radians, and the target's diagonal for the translation), and
    every pose past ``deadline`` (``time.perf_counter``).

    Returns a ``PosesResult`` with ``poses (K, 4, 4)`` for its rotations and
    translations (``solve_poses``).
    """

    def evaluate(rotations, translations):
        offsets = points @ rotations.transpose(0, 2, 1)
        value, gradient = implicit.side_implicit((offsets + translations[:, None]).reshape(-1, 3))
        gradient = gradient.reshape(offsets.shape)
        jacobian = np.concatenate([gradient, np.cross(offsets, gradient)], axis=2)
        return value.reshape(offsets.shape[:2]), jacobian

    return solve_poses(
        evaluate,
        lambda distances: robust_weights(distances, loss, trim, floor),
        poses[:, :3, :3],
        poses[:, :3, 3],
        iterations,
        implicit.scale,
        tolerance,
        deadline,
    )


def coherent(points, cells=50):
    """``points (m, 3)`` reordered cell by cell of a grid, so that neighbours follow
    each other: the tree walks of successive queries then share their boxes."""
    low, size = points.min(axis=0), np.ptp(points, axis=0).max() or 1.0
    cell = np.minimum((points - low) * (cells / size), cells - 1).astype(np.int64)
    return points[np.argsort((cell[:, 0] * cells + cell[:, 1]) * cells + cell[:, 2])]


def search(implicit, points, poses, loss=None, trim=0.0, floor=0.0, rounds=SEARCH, deadline=None):
    """The best of the candidate ``poses (K, 4, 4)`` for ``points (m, 3)``, by successive halving.

    Each round of ``SEARCH`` polishes the best poses of the previous round
    (``polish_many``) on more points, so that the few poses left are told apart on
    many samples; a round keeps one of each group of poses that polished into the same
    one. The first round polishes them all: a start's own distance says little of the
    basin it lies in. Where distinct poses come out nearly as good as the best (a near
    symmetry, or a partial scan that slides), the search looks around the best of them
    (``LOOK_AROUND``), again while that finds a better pose, before it chooses.

    ``rounds`` are the halving rounds before the looking around: ``SEARCH``, or its
    last rounds from the poses a ``screen`` kept. Past ``deadline`` the polishing stops
    and no further looking around begins.

    Returns ``(poses (k, 4, 4) best first, [(rms, pose)] best first, path of the best
    [(4, 4)], iterations)``.
    """
    problem = (implicit, points, loss, trim, floor, deadline)
    poses, rms, full_rms, paths, iterations = _halve(*problem, poses, [[p] for p in poses], rounds)
    for _ in range(LOOK_AROUND_PASSES):
        if deadline is not None and time.perf_counter() >= deadline:
            break
        rivals = _distinct(poses, rms, EQUALLY_GOOD * rms.min(), kept=RIVALS)
        if len(rivals) < 2:
            break
        starts = np.concatenate([_around(poses[k], points[: SEARCH[-1][1]]) for k in rivals])
        origins = np.repeat(rivals, len(starts) // len(rivals))
        start_paths = [paths[k] + [start] for k, start in zip(origins, starts, strict=True)]
        found, found_rms, found_full_rms, found_paths, used = _halve(
            *problem, starts, start_paths, LOOK_AROUND
        )
        best = rms.min()
        poses = np.concatenate([poses, found])
        rms = np.concatenate([rms, found_rms])
        full_rms = np.concatenate([full_rms, found_full_rms])
        paths, iterations = paths + found_paths, iterations + used
        if rms.min() > (1.0 - LOOK_AROUND_GAIN) * best:
            break
    order = np.argsort(rms)
    return poses[order], [(full_rms[k], poses[k]) for k in order], paths[order[0]], iterations


def _halve(implicit, points, loss, trim, floor, deadline, poses, paths, rounds):
    """Rounds of ``(kept, samples, iterations)`` of successive halving from ``poses (K, 4, 4)``.

    ``paths`` holds, for each pose, the list of ``(4, 4)`` poses that led to it.
    Returns ``(poses (k, 4, 4), trimmed rms (k,), rms (k,), paths, iterations)`` of the
    last round, in no particular order; distances are in target units, over the
    samples of the last round.
    """
    rms = np.zeros(len(poses))
    iterations = 0
    for kept, count, steps in rounds:
        order = _distinct(poses, rms, np.inf, SAME_DEG, kept) if kept else np.arange(len(poses))
        polished = polish_many(
            implicit, points[:count], poses[order], steps, loss, trim, floor, deadline=deadline
        )
        poses, distances = polished.path[-1], polished.values
        paths = [paths[k] + list(polished.path[1:, i]) for i, k in enumerate(order)]
        rms = trimmed_rms(distances)
        iterations += int(polished.iterations.sum())
    return poses, rms, np.sqrt(np.mean(distances**2, axis=1)), paths, iterations


def _distinct(poses, rms, limit, degrees=DISTINCT_DEG, kept=None):
    """Indices, best first, of poses ``(K, 4, 4)`` with ``rms (K,) <= limit``, each more
    than ``degrees`` of rotation from every better one chosen; at most ``kept`` of them.
    """
    order = np.argsort(rms, kind="stable")
    order = order[rms[order] <= limit]
    rotations = poses[order, :3, :3]
    cosine = (np.einsum("aij,bij->ab", rotations, rotations) - 1.0) / 2.0
    near = cosine > np.cos(np.radians(degrees))
    chosen = []
    for i in range(len(order)):
        if not near[i, chosen].any():
            chosen.append(i)
            if len(chosen) == kept:
                break
    return order[np.array(chosen, dtype=np.int64)]


_GOLDEN = (1.0 + np.sqrt(5.0)) / 2.0
_ICOSAHEDRON = np.array(  # unit vectors to the 12 vertices
    [[0, a, b * _GOLDEN] for a in (-1, 1) for b in (-1, 1)]
    + [[a, b * _GOLDEN, 0] for a in (-1, 1) for b in (-1, 1)]
    + [[a * _GOLDEN, 0, b] for a in (-1, 1) for b in (-1, 1)]
) / np.sqrt(1.0 + _GOLDEN**2)


def _around(pose, points):
    """``(13, 4, 4)``: the pose, and the pose turned by ``LOOK_AROUND_DEG`` about each of
    the 12 icosahedron directions through the centroid of the moved ``points (m, 3)``."""
    turns = exp(_ICOSAHEDRON * np.radians(LOOK_AROUND_DEG))
    centre = pose[:3, :3] @ points.mean(axis=0) + pose[:3, 3]
    out = np.tile(pose, (len(turns) + 1, 1, 1))
    out[1:, :3, :3] = turns @ pose[:3, :3]
    out[1:, :3, 3] = centre - turns @ (centre - pose[:3, 3])
    return out


class _Stage:
    """A fit problem on a set of samples, reweighted by a robust loss or trimming."""

    def __init__(self, target_part, implicit, points, loss, trim, floor):
        self.moving = Part("part", target_part.mesh)
        self.problem = Problem([target_part, self.moving])
        self.binding = self.problem.add(
            PointOnSurface(points, implicit.side_implicit), ("part", "target")
        )
        self.loss, self.trim, self.floor = loss, trim, floor
        self.count = len(points)

    def distances(self, pose):
        rotation, translation = pose[:3, :3], pose[:3, 3]
        return self.binding.term.implicit(self.binding.term.points @ rotation.T + translation)[0]

    def reweight(self, pose):
        weights = robust_weights(self.distances(pose)[None], self.loss, self.trim, self.floor)
        self.binding.sqrt_weight = np.sqrt(weights[0])[:, None]

    def run(self, pose, method, rounds, iterations, deadline=None):
        """Polish a pose; returns ``(pose, iterations, path, converged)``: converged where
        the last round ended by the method's stopping rule or moved the pose no more."""
        total, path, converged = 0, [pose], False
        for _ in range(rounds):
            if deadline is not None and time.perf_counter() >= deadline:
                break
            self.reweight(pose)
            state = self.problem.initial_state()
            state.rotations[1], state.translations[1] = pose[:3, :3], pose[:3, 3]
            result = solve(
                self.problem,
                method,
                state=state,
                tolerance=0.0,
                max_iterations=iterations,
                max_escapes=0,
                max_seconds=None
                if deadline is None
                else max(deadline - time.perf_counter(), LEAST_SECONDS),
            )
            total += result.iterations
            previous, pose = pose, result.poses["part"]
            path += [
                h_pose["part"]
                for h_pose in (self.problem.poses(h.state) for h in result.history[1:])
            ]
            converged = result.termination in STOPPED_BY_RULE
            moved = np.linalg.norm(pose[:3, 3] - previous[:3, 3])
            if rotation_angle_deg(pose, previous) < STAGE_STILL_DEG and moved < STAGE_STILL_SHIFT:
                converged = True
                break
        return pose, total, path, converged


class Normalized(NamedTuple):
    """The coordinates a fit works in: the part's points less their centroid, the
    target less its bounding box's centre, both over the target's diagonal, so that
    every tolerance, damping and step acts on numbers near one, whatever the units and
    however far from the origin the surfaces lie."""

    part_centre: np.ndarray
    target_centre: np.ndarray
    size: float

    @classmethod
    def of(cls, points, target_points):
        """The frame of part ``points (n, 3)`` and ``target_points (m, 3)``."""
        low, high = target_points.min(axis=0), target_points.max(axis=0)
        size = float(np.linalg.norm(high - low)) or 1.0
        return cls(points.mean(axis=0), 0.5 * (low + high), size)

    def part(self, points):
        return (points - self.part_centre) / self.size

    def target(self, points):
        return (points - self.target_centre) / self.size

    def world(self, poses):
        """``world_from_part (..., 4, 4)`` of poses ``(..., 4, 4)`` in this frame."""
        out = np.array(poses, dtype=float)
        rotation = out[..., :3, :3]
        out[..., :3, 3] = (
            self.size * out[..., :3, 3] + self.target_centre - rotation @ self.part_centre
        )
        return out

    def implicit(self, implicit):
        return _NormalizedImplicit(implicit, self)


class _NormalizedImplicit:
    """A target's implicit (``side_implicit``) queried in a ``Normalized`` frame:
    distances in target diagonals."""

    def __init__(self, implicit, frame):
        self.inner, self.frame = implicit, frame
        self.scale = implicit.scale / frame.size
        self.spacing = getattr(implicit, "spacing", 0.0) / frame.size

    def side_implicit(self, points):
        frame = self.frame
        value, gradient = self.inner.side_implicit(points * frame.size + frame.target_centre)
        return value / frame.size, gradient


SCREEN_ROUNDS = 2  # of ``SEARCH``, done by ``screen``


@dataclass
class Screened:
    """The first ``SCREEN_ROUNDS`` of a fit's search: ``poses (k, 4, 4)`` best first and
    ``points (m, 3)`` in the order the fit uses them, both in the fit's ``frame``
    (``Normalized``); ``inliers``, the share of the last round's samples within
    ``inlier_distance`` of the target at the best pose, and the pose iterations done."""

    poses: np.ndarray
    points: np.ndarray
    frame: "Normalized"
    inliers: float
    inlier_distance: float
    iterations: int
    candidates: int


def screen(points, target_mesh, implicit, seed=0, inlier_distance=None):
    """The cheap first part of ``fit(points, target_mesh)``: the candidate poses and the
    first ``SCREEN_ROUNDS`` rounds of the search, with its default loss, so that many
    targets can be compared on a few samples before the best are fitted on
    (``fit(..., screened=...)`` goes on from there, as a fit would have)."""
    given = np.asarray(points, dtype=float)
    frame = Normalized.of(given, np.asarray(target_mesh.vertices))
    points = frame.part(np.random.default_rng(seed).permutation(given))
    if inlier_distance is None:
        inlier_distance = INLIER_DISTANCE * frame.size
    implicit = frame.implicit(implicit)
    target = frame.target(_samples(target_mesh, TARGET_SAMPLES, seed + 2))
    starts = candidate_poses(frame.part(given), target, points, seed)
    poses, rms, _, _, iterations = _halve(
        implicit,
        points,
        "truncated",
        0.0,
        ROBUST_SCALE_FLOOR,
        None,
        starts,
        [[p] for p in starts],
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
        float(np.mean(np.abs(distances) <= inlier_distance)),
        float(inlier_distance),
        iterations,
        len(starts),
    )


def fit(
    part_mesh,
    target_mesh,
    samples=DEFAULT_SAMPLES,
    method="newton",
    loss="truncated",
    trim=0.0,
    seed=0,
    implicit=None,
    inlier_distance=None,
    min_inliers=MIN_INLIERS,
    retries=POOR_FIT_RETRIES,
    screened=None,
    max_seconds=None,
    deadline=None,
):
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
    max_seconds : past this time (or the ``time.perf_counter`` ``deadline``) the search
        and the refinement stop where they are and no retry begins; the result has
        ``time_limited`` set where that cut its work short, and is then
        ``not_converged`` at best. Default: none, or
        ``GLOBAL_SECONDS`` for a global nlopt ``method``.

    The status is ``poor_fit`` below ``min_inliers``, else ``converged`` where the
    refinement stopped by its rule (a step below ``FIT_STEP_TOLERANCE``, or
    ``CLOUD_STEP_TOLERANCE`` of a point-cloud target's spacing; for another method, a
    stationary point or no progress), else ``not_converged``.
    """
    if not 0.0 <= trim < 0.5:
        raise ValueError(f"trim is a fraction below one half, got {trim}")
    if loss is not None and loss not in LOSSES:
        raise ValueError(f"unknown loss {loss!r}; known: {', '.join(LOSSES)}")
    if not 0.0 <= min_inliers <= 1.0:
        raise ValueError(f"min_inliers is a share from 0 to 1, got {min_inliers}")
    cloud_target = isinstance(target_mesh, np.ndarray)
    if cloud_target and method != "newton":
        raise ValueError(f"a point-cloud target takes method 'newton' only, not {method!r}")
    start = time.perf_counter()
    if deadline is None:
        seconds = time_limit(method, max_seconds)
        deadline = None if seconds is None else start + seconds
    if implicit is None:
        implicit = PointsImplicit(target_mesh) if cloud_target else MeshImplicit(target_mesh)
    target_points = np.asarray(target_mesh if cloud_target else target_mesh.vertices)
    if screened is not None:
        frame, points = screened.frame, screened.points
        poses, rounds = screened.poses, SEARCH[SCREEN_ROUNDS:]
        iterations = screened.iterations
    else:
        given = np.asarray(part_mesh, dtype=float) if isinstance(part_mesh, np.ndarray) else None
        if given is None:
            given = part_mesh.sample(int(samples), seed=np.random.default_rng(seed))
        frame = Normalized.of(given, target_points)
        # any prefix of the permuted points is a fair subset
        points = frame.part(np.random.default_rng(seed).permutation(given))
        target = frame.target(_samples(target_mesh, TARGET_SAMPLES, seed + 2))
        poses = candidate_poses(frame.part(given), target, points, seed)
        rounds, iterations = SEARCH, 0
    if inlier_distance is None:
        inlier_distance = INLIER_DISTANCE * frame.size
    if not inlier_distance > 0:
        raise ValueError(f"inlier_distance is a positive length, got {inlier_distance}")
    outer_implicit, implicit, floor = implicit, frame.implicit(implicit), ROBUST_SCALE_FLOOR
    ranked, candidates, path, searched = search(
        implicit, points, poses, loss, trim, floor, rounds, deadline
    )
    iterations += searched
    pose = ranked[0]
    count = len(points) if method == "newton" else min(len(points), MEDIUM_SAMPLES)
    tolerance = FIT_STEP_TOLERANCE
    if cloud_target:  # the nearest point jumps: steps end at a fraction of the spacing
        tolerance = max(tolerance, CLOUD_STEP_TOLERANCE * implicit.spacing / implicit.scale)
    refined = polish_many(
        implicit,
        coherent(points[:count]),
        pose[None],
        REFINE_ITERATIONS,
        loss,
        trim,
        floor,
        tolerance,
        deadline,
    )
    pose, distances = refined.path[-1, 0], refined.values
    converged = bool(refined.converged[0])
    path += list(refined.path[1 : refined.iterations[0] + 1, 0])
    iterations += int(refined.iterations[0])
    if method != "newton":
        normalized = target_mesh.copy()
        normalized.apply_translation(-frame.target_centre)
        normalized.apply_scale(1.0 / frame.size)
        final = _Stage(Part("target", normalized, fixed=True), implicit, points, loss, trim, floor)
        pose, used, tail, converged = final.run(
            pose, method, rounds=2, iterations=10, deadline=deadline
        )
        iterations += used
        path += tail
        distances = final.distances(pose)[None]
    distances = frame.size * distances
    rms, trimmed = float(np.sqrt(np.mean(distances**2))), float(trimmed_rms(distances)[0])
    inliers = float(np.mean(np.abs(distances) <= inlier_distance))
    # a refinement that stopped by its rule began in time, after the whole search
    past = deadline is not None and time.perf_counter() >= deadline
    limited = past and not converged
    if inliers < min_inliers:
        status = "poor_fit"
    else:
        status = "converged" if converged else "not_converged"
    alternatives = [
        (frame.world(pose), frame.size * value)
        for pose, value in _equally_good(candidates, EQUALLY_GOOD_SLACK)
    ]
    limited = limited or (status == "poor_fit" and retries > 0 and past)  # no retry begun
    if status == "poor_fit" and retries > 0 and not past:
        again = fit(
            part_mesh,
            target_mesh,
            samples,
            method,
            loss,
            trim,
            seed + 1,
            outer_implicit,
            inlier_distance,
            min_inliers,
            retries - 1,
            deadline=deadline,
        )
        limited = again.time_limited
        if again.inliers > inliers:
            return replace(
                again, iterations=again.iterations + iterations, seconds=time.perf_counter() - start
            )
        iterations += again.iterations
    return FitResult(
        world_from_part=frame.world(pose),
        rms=rms,
        trimmed_rms=trimmed,
        iterations=iterations,
        seconds=time.perf_counter() - start,
        samples=len(points),
        status=status,
        inliers=inliers,
        inlier_distance=float(inlier_distance),
        ambiguous=len(alternatives) > 1,
        alternatives=alternatives if len(alternatives) > 1 else [],
        path=list(frame.world(np.array(path))),
        candidates=len(poses) if screened is None else screened.candidates,
        time_limited=limited,
    )


def _equally_good(candidates, slack):
    """Distinct poses (more than 5 degrees apart) whose rms is close to the first's.

    ``candidates`` are ``(rms over all samples, pose)``, the chosen one first.

    Close means within ``EQUALLY_GOOD`` times the best, plus ``slack`` (a length): on
    an exact copy the best fits to roundoff while a symmetric pose differs by the
    tessellation.
    """
    rms = np.array([value for value, _ in candidates])
    poses = np.array([pose for _, pose in candidates])
    close = np.flatnonzero(rms <= EQUALLY_GOOD * rms[0] + slack)
    chosen = close[_distinct(poses[close], np.arange(close.size), np.inf)]
    return [(poses[k], rms[k]) for k in chosen]


def pose_error(estimate, truth):
    """``(rotation error in degrees, translation error)`` between two poses."""
    return rotation_angle_deg(estimate, truth), float(
        np.linalg.norm(estimate[:3, 3] - truth[:3, 3])
    )
