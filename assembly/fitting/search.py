"""A fit's global search: from every candidate pose to the best few, by successive halving.

Rounds polish all candidates (``assembly.fitting.candidates``) on 81 samples, then the
best 12 distinct poses on 100, the best 6 of those on 300 and the best 3 on 1,000, each
round by a Levenberg-Marquardt vectorized over poses (``polish_many``). Where distinct
poses tie nearly, the search turns each of the best three by 12 degrees in 12
directions and halves again, while that finds better poses; the lowest trimmed RMS
wins. All of it works in the fit's ``Normalized`` frame.
"""

import time
from typing import NamedTuple

import numpy as np
import trimesh

from assembly.fitting.candidates import TARGET_SAMPLES, candidate_poses, surface_samples
from assembly.fitting.measures import trimmed_rms
from assembly.fitting.normalized import Normalized
from assembly.fitting.polish import SideImplicit, polish_many
from energies.rotations import exp

# successive halving of the candidates: (poses kept (None: all), samples, iterations) per round
SEARCH = ((None, 81, 3), (12, 100, 8), (6, 300, 8), (3, 1000, 5))
# around each of the best RIVALS nearly equal poses: 13 starts each, then halving again;
# repeated while a pass lowers the best trimmed rms by more than LOOK_AROUND_GAIN
LOOK_AROUND = ((None, 100, 10), (6, 300, 8), (3, 1000, 5))
LOOK_AROUND_DEG = 12.0
LOOK_AROUND_PASSES = 3
LOOK_AROUND_GAIN = 0.01
RIVALS = 3
DISTINCT_DEG = 5.0
SAME_DEG = 0.5  # polished poses closer than this are one: a round keeps only the best
EQUALLY_GOOD = 1.25  # rms ratio within which two distinct poses count as equally good


class Searched(NamedTuple):
    """What a search found, in its frame: ``poses (k, 4, 4)`` best first,
    ``candidates`` as ``[(rms, pose (4, 4))]`` in that order (rms over the last round's
    samples), the ``path`` of ``(4, 4)`` poses from the best one's start to it, and the
    pose ``iterations`` done."""

    poses: np.ndarray
    candidates: list
    path: list
    iterations: int


def search(
    implicit: SideImplicit,
    points: np.ndarray,
    poses: np.ndarray,
    loss: str | None = None,
    trim: float = 0.0,
    floor: float = 0.0,
    rounds: tuple = SEARCH,
    deadline: float | None = None,
) -> Searched:
    """The best of the candidate ``poses`` for ``points``, by successive halving.

    Each round of ``SEARCH`` polishes the best poses of the previous round
    (``polish_many``) on more points, so that the few poses left are told apart on
    many samples; a round keeps one of each group of poses that polished into the same
    one. The first round polishes them all: a start's own distance says little of the
    basin it lies in. Where distinct poses come out nearly as good as the best (a near
    symmetry, or a partial scan that slides), the search looks around the best of them
    (``LOOK_AROUND``), again while that finds a better pose, before it chooses.

    Parameters
    ----------
    implicit : the target, in the frame of ``poses``
    points : (m, 3) float, the part's samples, part frame; each round takes a prefix
    poses : (K, 4, 4) float, target from part, the candidates
    loss, trim, floor : the weighting (``polish.robust_weights``)
    rounds : ``(kept, samples, iterations)`` of the halving before the looking around:
        ``SEARCH``, or its last rounds from the poses a ``screen`` kept
    deadline : a ``time.perf_counter`` time past which the polishing stops and no
        further looking around begins

    Returns
    -------
    ``Searched``, in the frame of ``poses``
    """
    problem = (implicit, points, loss, trim, floor, deadline)
    poses, rms, full_rms, paths, iterations = halve(*problem, poses, [[p] for p in poses], rounds)
    for _ in range(LOOK_AROUND_PASSES):
        if deadline is not None and time.perf_counter() >= deadline:
            break
        rivals = _distinct(poses, rms, EQUALLY_GOOD * rms.min(), kept=RIVALS)
        if len(rivals) < 2:
            break
        starts = np.concatenate([_around(poses[k], points[: SEARCH[-1][1]]) for k in rivals])
        origins = np.repeat(rivals, len(starts) // len(rivals))
        start_paths = [paths[k] + [start] for k, start in zip(origins, starts, strict=True)]
        found, found_rms, found_full_rms, found_paths, used = halve(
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
    return Searched(
        poses[order], [(full_rms[k], poses[k]) for k in order], paths[order[0]], iterations
    )


def halve(
    implicit: SideImplicit,
    points: np.ndarray,
    loss: str | None,
    trim: float,
    floor: float,
    deadline: float | None,
    poses: np.ndarray,
    paths: list,
    rounds: tuple,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list, int]:
    """Rounds of ``(kept, samples, iterations)`` of successive halving from ``poses (K, 4, 4)``.

    ``implicit``, ``points``, the weighting and ``deadline`` are as ``search`` takes
    them; ``paths`` holds, for each pose, the list of ``(4, 4)`` poses that led to it.
    Returns ``(poses (k, 4, 4), trimmed rms (k,), rms (k,), paths, iterations)`` of the
    last round, in no particular order; distances are in the units of ``implicit``,
    over the samples of the last round.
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


def equally_good(candidates: list, slack: float) -> list:
    """Distinct poses (more than ``DISTINCT_DEG`` apart) whose rms is close to the first's.

    Close means within ``EQUALLY_GOOD`` times the best, plus ``slack``: on an exact copy
    the best fits to roundoff while a symmetric pose differs by the tessellation.

    Parameters
    ----------
    candidates : ``[(rms over all samples, pose (4, 4))]``, the chosen one first
        (``Searched.candidates``)
    slack : a length, in the units of the rms

    Returns
    -------
    ``[(pose (4, 4), rms)]``, the chosen one first
    """
    rms = np.array([value for value, _ in candidates])
    poses = np.array([pose for _, pose in candidates])
    close = np.flatnonzero(rms <= EQUALLY_GOOD * rms[0] + slack)
    chosen = close[_distinct(poses[close], np.arange(close.size), np.inf)]
    return [(poses[k], rms[k]) for k in chosen]


class SearchStart(NamedTuple):
    """Where a fit's search begins, in its ``frame``: the part's ``points (m, 3)`` in
    the order the fit uses them (any prefix is a fair subset), the ``poses (k, 4, 4)``
    to search from, the ``rounds`` of ``SEARCH`` left, the pose ``iterations`` done to
    find those poses and the number of ``candidates`` they came from."""

    frame: Normalized
    points: np.ndarray
    poses: np.ndarray
    rounds: tuple
    iterations: int
    candidates: int


def begin(given: np.ndarray, target: trimesh.Trimesh | np.ndarray, seed: int) -> SearchStart:
    """The start of a whole search: every candidate pose, all of ``SEARCH`` to go.

    Parameters
    ----------
    given : (n, 3) float, the part's samples, part frame
    target : the target's mesh or ``(n, 3)`` points, target frame
    seed : of the samples' order, the target's samples and the candidates
    """
    vertices = target if isinstance(target, np.ndarray) else target.vertices
    frame = Normalized.of(given, np.asarray(vertices))
    points = frame.part(np.random.default_rng(seed).permutation(given))
    target_points = frame.target(surface_samples(target, TARGET_SAMPLES, seed + 2))
    poses = candidate_poses(frame.part(given), target_points, points, seed)
    return SearchStart(frame, points, poses, SEARCH, 0, len(poses))
