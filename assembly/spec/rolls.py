"""Free rolls: the mates without ``twist`` about whose axis a part is left free to turn."""

import numpy as np

from assembly.core.analysis import PartFreedom
from assembly.core.problem import Problem
from assembly.core.state import State
from assembly.spec.reading import Spec
from energies.tolerances import ROLL_ON_AXIS, ROLL_PARALLEL_COSINE


def free_rolls(spec: Spec, problem: Problem, state: State, moving: list[PartFreedom]) -> list[str]:
    """``"a-b"`` of each mate without ``twist`` that a part is left free to turn about:
    a rotation freedom (of ``moving``, the freedoms of the parts that have some) along
    the mate's axis, through its origin (world frame)."""
    poses = problem.poses(state)
    rotations = {f.part: f.rotations for f in moving if f.rotations}
    out = []
    for constraint in spec.constraints:
        if constraint.type != "mate" or constraint.keys.get("twist") is not None:
            continue
        part_name, port_name = constraint.keys["a"].split(".", 1)
        other = constraint.keys["b"].split(".", 1)[0]
        turns = rotations.get(part_name, []) + rotations.get(other, [])
        if not turns:
            continue
        part = spec.parts[spec.index[part_name]]
        pose = poses[part_name]
        port = part.ports[port_name]
        axis, origin = pose[:3, :3] @ port.axis, pose[:3, :3] @ port.origin + pose[:3, 3]
        for turn in turns:
            offset = origin - turn.point
            off_axis = np.linalg.norm(offset - (offset @ turn.axis) * turn.axis)
            if (
                abs(axis @ turn.axis) > ROLL_PARALLEL_COSINE
                and off_axis <= ROLL_ON_AXIS * part.size
            ):
                out.append(f"{constraint.keys['a']}-{constraint.keys['b']}")
                break
    return out
