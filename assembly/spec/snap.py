"""Snapping: nearby, roughly opposed ports of different parts mate themselves."""

import numpy as np
from scipy.spatial import cKDTree

from assembly.spec.reading import Spec

OPPOSED_WITHIN_DEG = 30.0
TWIST_STEP_DEG = 90.0


def snap_mates(
    spec: Spec, distance: float, twist_step: float = TWIST_STEP_DEG
) -> list[tuple[dict, str]]:
    """Mates for port pairs within ``distance`` (world units, at the start poses) whose
    axes are within ``OPPOSED_WITHIN_DEG`` of opposed.

    Ports already used by a listed mate are left out; each port takes at most one
    partner, the nearest pairs first. Where both ports have an ``up``, the mate takes
    the ``twist`` (degrees) nearest to the layout's among multiples of ``twist_step``,
    so that a layout drawn square stays square. Returns the new mates as ``(entry,
    where)`` pairs, entries as a spec file gives them; add them with
    ``spec.add(entry, where, snapped=True)``.
    """
    used = mated_ports(spec)
    names, origins, axes, ups, owners = [], [], [], [], []
    for k, part in enumerate(spec.parts):
        rotation, translation = part.world_from_part[:3, :3], part.world_from_part[:3, 3]
        for port_name, port in part.ports.items():
            reference = f"{part.name}.{port_name}"
            if reference not in used:
                names.append(reference)
                origins.append(rotation @ port.origin + translation)
                axes.append(rotation @ port.axis)
                ups.append(None if port.up is None else rotation @ port.up)
                owners.append(k)
    if len(names) < 2 or distance <= 0:
        return []
    origins, axes, owners = np.array(origins), np.array(axes), np.array(owners)
    pairs = np.array(sorted(cKDTree(origins).query_pairs(distance)), dtype=np.int64).reshape(-1, 2)
    i, j = pairs[:, 0], pairs[:, 1]
    opposed = np.einsum("ij,ij->i", axes[i], axes[j]) <= -np.cos(np.radians(OPPOSED_WITHIN_DEG))
    keep = (owners[i] != owners[j]) & opposed
    i, j = i[keep], j[keep]
    gaps = np.linalg.norm(origins[i] - origins[j], axis=1)
    taken, mates = set(), []
    for a, b in zip(
        i[np.argsort(gaps, kind="stable")], j[np.argsort(gaps, kind="stable")], strict=True
    ):
        if a in taken or b in taken:
            continue
        taken.update((a, b))
        entry = {"type": "mate", "a": names[a], "b": names[b]}
        if ups[a] is not None and ups[b] is not None:
            entry["twist"] = nearest_twist(axes[a], ups[a], ups[b], twist_step)
        mates.append((entry, f"snap[{len(mates)}]"))
    return mates


def nearest_twist(axis_a: np.ndarray, up_a: np.ndarray, up_b: np.ndarray, step: float) -> float:
    """The multiple of ``step`` degrees nearest to the twist of ``up_b (3,)`` from ``up_a
    (3,)`` about ``axis_a (3,)``, all in one frame (the ``mate`` term's convention:
    ``up_b = cos t up_a + sin t axis_a x up_a``), in ``(-180, 180]``."""
    angle = np.degrees(np.arctan2(np.cross(axis_a, up_a) @ up_b, up_a @ up_b))
    twist = float(step * np.round(angle / step))
    twist = (twist + 180.0) % 360.0 - 180.0
    return 180.0 if twist == -180.0 else twist + 0.0


def mated_ports(spec: Spec) -> set[str]:
    """``{"part.port"}`` of the ports that the spec's mates use."""
    return {c.keys[side] for c in spec.constraints if c.type == "mate" for side in ("a", "b")}


def unmatched_ports(spec: Spec) -> list[str]:
    """``part.port`` of every port that no mate uses, in spec order."""
    used = mated_ports(spec)
    return [
        f"{part.name}.{port}"
        for part in spec.parts
        for port in part.ports
        if f"{part.name}.{port}" not in used
    ]
