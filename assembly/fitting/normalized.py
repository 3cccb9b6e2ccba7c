"""The frame a fit works in, so that its numbers are near one whatever the units.

The part's points lose their centroid, the target its bounding box's centre, and both
are divided by the target's diagonal: every tolerance, damping and step of the search
and the refinement then acts alike on a part of a micron and on one of a kilometre,
however far from the origin the surfaces lie.
"""

from typing import NamedTuple, Self

import numpy as np
import trimesh

from energies.implicit import MeshImplicit, PointsImplicit


class Normalized(NamedTuple):
    """A fit's frame: ``part_centre (3,)`` (part frame) and ``target_centre (3,)``
    (target frame) are its origins, ``size`` (target units) its unit of length."""

    part_centre: np.ndarray
    target_centre: np.ndarray
    size: float

    @classmethod
    def of(cls, points: np.ndarray, target_points: np.ndarray) -> Self:
        """The frame of a part and a target.

        Parameters
        ----------
        points : (n, 3) float, the part's samples, part frame
        target_points : (m, 3) float, the target's vertices or points, target frame
        """
        low, high = target_points.min(axis=0), target_points.max(axis=0)
        size = float(np.linalg.norm(high - low)) or 1.0
        return cls(points.mean(axis=0), 0.5 * (low + high), size)

    def part(self, points: np.ndarray) -> np.ndarray:
        """``(..., 3)`` points of the part frame in this one."""
        return (points - self.part_centre) / self.size

    def target(self, points: np.ndarray) -> np.ndarray:
        """``(..., 3)`` points of the target frame in this one."""
        return (points - self.target_centre) / self.size

    def target_mesh(self, mesh: trimesh.Trimesh) -> trimesh.Trimesh:
        """A copy of the target's ``mesh`` (target frame) in this frame."""
        moved = mesh.copy()
        moved.apply_translation(-self.target_centre)
        moved.apply_scale(1.0 / self.size)
        return moved

    def world(self, poses: np.ndarray) -> np.ndarray:
        """``world_from_part (..., 4, 4)``, target from part frame, of poses ``(..., 4,
        4)`` in this frame."""
        out = np.array(poses, dtype=float)
        rotation = out[..., :3, :3]
        out[..., :3, 3] = (
            self.size * out[..., :3, 3] + self.target_centre - rotation @ self.part_centre
        )
        return out

    def local(self, world_from_part: np.ndarray) -> np.ndarray:
        """The pose ``(4, 4)`` in this frame of ``world_from_part (4, 4)`` (the inverse
        of ``world``)."""
        out = np.array(world_from_part, dtype=float)
        rotation = out[:3, :3]
        out[:3, 3] = (out[:3, 3] - self.target_centre + rotation @ self.part_centre) / self.size
        return out

    def increments(self, pose: np.ndarray) -> np.ndarray:
        """``(6, 6)``: the increments (translation, rotation; target frame) of
        ``world(pose)`` from those of ``pose (4, 4)`` in this frame. A turn ``dw`` turns
        the part's centre, which shifts the world pose by ``(R c) x dw``."""
        change = np.eye(6)
        change[:3, :3] *= self.size
        change[:3, 3:] = np.cross(np.eye(3), pose[:3, :3] @ self.part_centre)
        return change

    def implicit(self, implicit: MeshImplicit | PointsImplicit) -> "NormalizedImplicit":
        """The target's ``implicit`` (target frame) queried in this frame."""
        return NormalizedImplicit(implicit, self)


class NormalizedImplicit:
    """A target's implicit queried in a ``Normalized`` frame: points in that frame,
    distances in target diagonals.

    Parameters
    ----------
    implicit : the target's ``MeshImplicit`` or ``PointsImplicit``, target frame
    frame : the fit's frame

    Attributes: ``scale`` and ``spacing`` (a point cloud's; 0 for a mesh) of the
    implicit, in target diagonals.
    """

    def __init__(self, implicit: MeshImplicit | PointsImplicit, frame: Normalized) -> None:
        self.inner, self.frame = implicit, frame
        self.scale = implicit.scale / frame.size
        self.spacing = getattr(implicit, "spacing", 0.0) / frame.size

    def side_implicit(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance and its gradient at ``points``.

        Parameters
        ----------
        points : (n, 3) float, this frame

        Returns
        -------
        values : (n,) float, target diagonals
        gradients : (n, 3) float, unit, of either frame (they differ by a shift and a
            scale only)
        """
        frame = self.frame
        value, gradient = self.inner.side_implicit(points * frame.size + frame.target_centre)
        return value / frame.size, gradient
