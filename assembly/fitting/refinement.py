"""A fit's refinement: the search's winner polished on all samples.

With ``newton``, the pose is polished on all samples (a query costs 1 to 2
microseconds a point, the samples in grid order so that successive queries share
their tree walks) until its step is below ``FIT_STEP_TOLERANCE``, at most
``REFINE_ITERATIONS`` iterations. Another method polishes it so on up to
``MEDIUM_SAMPLES`` samples, then takes it on all of them through ``assembly.solvers``
(``MethodStage``), reweighting between its rounds.
"""

import time
from typing import NamedTuple

import numpy as np
import trimesh

from assembly.core.part import Part
from assembly.core.problem import Problem
from assembly.fitting.measures import rotation_angle_deg
from assembly.fitting.normalized import Normalized, NormalizedImplicit
from assembly.fitting.polish import polish_many, robust_weights
from assembly.solvers import solve
from assembly.solvers.result import Termination
from energies.terms import PointOnSurface
from energies.tolerances import (
    CLOUD_STEP_TOLERANCE,
    FIT_STEP_TOLERANCE,
    LEAST_SECONDS,
    STAGE_STILL_DEG,
    STAGE_STILL_SHIFT,
)

REFINE_ITERATIONS = 12  # at most, on all samples, from the search's optimum
MEDIUM_SAMPLES = 10_000  # another method than newton refines on this many
METHOD_ROUNDS = 2  # reweightings of a refinement by another method
METHOD_ITERATIONS = 10  # the method's iterations in each
COHERENT_CELLS = 50  # cells along the longest side of the grid that orders the samples
STOPPED_BY_RULE = (Termination.CONVERGED, Termination.STATIONARY, Termination.SMALL_STEP)


def coherent(points: np.ndarray, cells: int = COHERENT_CELLS) -> np.ndarray:
    """``points (m, 3)`` reordered cell by cell of a grid of ``cells`` along their
    longest side, so that neighbours follow each other: the tree walks of successive
    queries then share their boxes."""
    low, size = points.min(axis=0), np.ptp(points, axis=0).max() or 1.0
    cell = np.minimum((points - low) * (cells / size), cells - 1).astype(np.int64)
    return points[np.argsort((cell[:, 0] * cells + cell[:, 1]) * cells + cell[:, 2])]


class Refined(NamedTuple):
    """A refined ``pose (4, 4)`` and the ``distances (1, m)`` of all samples there,
    both in the fit's frame; ``converged`` where the refinement stopped by its rule,
    the ``path`` of ``(4, 4)`` poses it took after its start, and its pose
    ``iterations``."""

    pose: np.ndarray
    distances: np.ndarray
    converged: bool
    path: list
    iterations: int


def step_tolerance(implicit: NormalizedImplicit, target: trimesh.Trimesh | np.ndarray) -> float:
    """The step (radians, and target diagonals) below which a fitted pose has stopped:
    ``FIT_STEP_TOLERANCE``, or on a point cloud ``CLOUD_STEP_TOLERANCE`` of its spacing
    where that is more, as its nearest point jumps."""
    if isinstance(target, np.ndarray):
        return max(FIT_STEP_TOLERANCE, CLOUD_STEP_TOLERANCE * implicit.spacing / implicit.scale)
    return FIT_STEP_TOLERANCE


def refine(
    implicit: NormalizedImplicit,
    points: np.ndarray,
    pose: np.ndarray,
    target: trimesh.Trimesh | np.ndarray,
    frame: Normalized,
    method: str,
    loss: str | None,
    trim: float,
    floor: float,
    deadline: float | None,
) -> Refined:
    """The search's best ``pose`` refined on all ``points``.

    Parameters
    ----------
    implicit : the target in the fit's frame
    points : (m, 3) float, the part's samples, part frame
    pose : (4, 4) float, target from part, the fit's frame
    target : the target's mesh or ``(n, 3)`` points, target frame; a point cloud ends
        its steps at ``CLOUD_STEP_TOLERANCE`` of its spacing, as its nearest point jumps
    frame : the fit's frame
    method : ``newton``, or another least-squares method of ``assembly.solvers``
    loss, trim, floor : the weighting (``polish.robust_weights``)
    deadline : a ``time.perf_counter`` time past which the refinement stops
    """
    count = len(points) if method == "newton" else min(len(points), MEDIUM_SAMPLES)
    tolerance = step_tolerance(implicit, target)
    polished = polish_many(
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
    pose, distances = polished.path[-1, 0], polished.values
    converged = bool(polished.converged[0])
    path = list(polished.path[1 : polished.iterations[0] + 1, 0])
    iterations = int(polished.iterations[0])
    if method != "newton":
        target_part = Part("target", frame.target_mesh(target), fixed=True)
        stage = MethodStage(target_part, implicit, points, loss, trim, floor)
        pose, used, tail, converged = stage.run(
            pose, method, METHOD_ROUNDS, METHOD_ITERATIONS, deadline
        )
        iterations += used
        path += tail
        distances = stage.distances(pose)[None]
    return Refined(pose, distances, converged, path, iterations)


class MethodStage:
    """A fit problem on a set of samples for a method of ``assembly.solvers``,
    reweighted by a robust loss or trimming between its rounds.

    Parameters
    ----------
    target_part : the fixed target, in the fit's frame; the moving part shares its
        mesh, which gives the problem its scale of lengths (the term reads ``implicit``)
    implicit : the target's implicit, in the fit's frame
    points : (m, 3) float, the part's samples, part frame
    loss, trim, floor : the weighting (``polish.robust_weights``)
    """

    def __init__(
        self,
        target_part: Part,
        implicit: NormalizedImplicit,
        points: np.ndarray,
        loss: str | None,
        trim: float,
        floor: float,
    ) -> None:
        self.problem = Problem([target_part, Part("part", target_part.mesh)])
        self.binding = self.problem.add(
            PointOnSurface(points, implicit.side_implicit), ("part", "target")
        )
        self.loss, self.trim, self.floor = loss, trim, floor

    def distances(self, pose: np.ndarray) -> np.ndarray:
        """``(m,)`` signed distances (target diagonals) of the samples at ``pose (4,
        4)``, target from part."""
        rotation, translation = pose[:3, :3], pose[:3, 3]
        return self.binding.term.implicit(self.binding.term.points @ rotation.T + translation)[0]

    def reweight(self, pose: np.ndarray) -> None:
        """Weigh the samples by their distances at ``pose (4, 4)``."""
        weights = robust_weights(self.distances(pose)[None], self.loss, self.trim, self.floor)
        self.binding.sqrt_weight = np.sqrt(weights[0])[:, None]

    def run(
        self,
        pose: np.ndarray,
        method: str,
        rounds: int,
        iterations: int,
        deadline: float | None = None,
    ) -> tuple[np.ndarray, int, list, bool]:
        """Polish ``pose (4, 4)`` by ``method`` in at most ``rounds`` reweightings of at
        most ``iterations`` each, none begun past ``deadline`` (``time.perf_counter``).

        Returns ``(pose (4, 4), iterations, path, converged)``: the path holds the
        ``(4, 4)`` poses from the start on; converged where the last round ended by the
        method's stopping rule or moved the pose no more (``STAGE_STILL_DEG``,
        ``STAGE_STILL_SHIFT``)."""
        total, path, converged = 0, [pose], False
        for _ in range(rounds):
            if deadline is not None and time.perf_counter() >= deadline:
                break
            self.reweight(pose)
            state = self.problem.initial_state()
            state.rotations[1], state.translations[1] = pose[:3, :3], pose[:3, 3]
            left = None if deadline is None else max(deadline - time.perf_counter(), LEAST_SECONDS)
            result = solve(
                self.problem,
                method,
                state=state,
                tolerance=0.0,
                max_iterations=iterations,
                max_escapes=0,
                max_seconds=left,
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
