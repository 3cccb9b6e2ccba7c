"""A planned motion as poses sampled along it, for pictures."""

import numpy as np

from assembly.core.part import Part
from assembly.dynamics.motion.plan import Motion


def motion_path(
    parts: list[Part], poses: dict[str, np.ndarray], motion: Motion
) -> list[dict[str, np.ndarray]]:
    """The whole motion as a list of ``{name: world_from_part (4, 4)}``, one entry per
    sample of each flight in turn: the parts not yet flown wait at their starts, those
    flown stay in place."""
    current = {part.name: np.asarray(poses[part.name]) for part in parts}
    for flight in motion.flights:
        current[flight.part] = flight.start
    out = []
    for flight in motion.flights:
        path = flight.solved.path
        for rotation, translation in zip(path.rotations, path.translations, strict=True):
            pose = np.eye(4)
            pose[:3, :3], pose[:3, 3] = rotation, translation
            current[flight.part] = pose
            out.append(dict(current))
    return out
