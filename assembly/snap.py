"""Snapping: nearby, roughly opposed ports of different parts mate themselves."""

import numpy as np
from scipy.spatial import cKDTree

OPPOSED_WITHIN_DEG = 30.0


def snap_mates(spec, distance):
    """Mates for port pairs within ``distance`` whose axes are within 30 degrees of opposed.

    Ports already used by a listed mate are left out; each port takes at most one
    partner, the nearest pairs first. Returns the new mates as ``(entry, where)`` pairs,
    entries as a spec file gives them; add them with ``spec.add(entry, where, snapped=True)``.
    """
    used = {c.keys[s] for c in spec.constraints if c.type == "mate" for s in ("a", "b")}
    names, origins, axes, owners = [], [], [], []
    for k, part in enumerate(spec.parts):
        rotation, translation = part.world_from_part[:3, :3], part.world_from_part[:3, 3]
        for port_name, port in part.ports.items():
            reference = f"{part.name}.{port_name}"
            if reference not in used:
                names.append(reference)
                origins.append(rotation @ port.origin + translation)
                axes.append(rotation @ port.axis)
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
        mates.append(({"type": "mate", "a": names[a], "b": names[b]}, f"snap[{len(mates)}]"))
    return mates
