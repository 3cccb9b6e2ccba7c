"""A shape signature of a surface, partial scans included, in absolute units.

At each radius ``r`` of a grid ``RADIUS_BASE ** k`` (any unit: a grid of powers), a
neighbourhood of that radius around each of ``QUERIES`` points gives its surface
variation: the smallest eigenvalue of the neighbourhood's covariance over their sum
(0 on a plane, growing with the curvature as ``(r / radius)^2``, near 1/3 at an edge or
a corner). The signature is its distribution (``BINS`` bins of its square root) at each
radius from ``LOW`` to ``HIGH`` of the surface's diameter. The distribution is local, so a
partial scan has nearly the signature of its whole part; it is absolute, so a part
scaled by 1.25 has its curves shifted by that factor in radius. Two signatures are
compared on the radii of the library part (``distance``).
"""

import numpy as np
from scipy.spatial import cKDTree

from energies.tolerances import TINY

RADIUS_BASE = 2.0**0.25
LOW, HIGH = 0.03, 0.25  # of the diameter: above the noise, below the whole
QUERIES = 300
BINS = np.linspace(0.0, np.sqrt(1.0 / 3.0), 9)
MIN_NEIGHBOURS = 8


def diameter(points: np.ndarray) -> float:
    """The largest distance between two of ``points (n, 3)`` (their units), to a few
    percent: the largest extent over 31 directions (the principal axes and a fixed
    spread)."""
    centred = points - points.mean(axis=0)
    axes = np.linalg.eigh(centred.T @ centred)[1].T
    spread = np.random.default_rng(0).normal(size=(28, 3))
    directions = np.concatenate([axes, spread / np.linalg.norm(spread, axis=1)[:, None]])
    return float(np.ptp(centred @ directions.T, axis=0).max())


def radius_indices(low: float, high: float) -> np.ndarray:
    """``(k,)`` integers ``k``, ascending, with ``RADIUS_BASE ** k`` from ``low`` to
    ``high`` (lengths)."""
    scale = np.log(RADIUS_BASE)
    return np.arange(int(np.ceil(np.log(low) / scale)), int(np.floor(np.log(high) / scale)) + 1)


def signature(points: np.ndarray, indices: np.ndarray, seed: int = 0) -> dict:
    """``{k: (len(BINS) - 1,) distribution}`` of the surface variation of ``points
    (n, 3)`` at each radius ``RADIUS_BASE ** k`` (the points' units) for ``k`` in
    ``indices``, around at most ``QUERIES`` of the points drawn with ``seed``; a
    radius whose neighbourhoods mostly hold fewer than ``MIN_NEIGHBOURS`` points is
    left out.

    Each pair (query, point) within the largest radius falls in one shell between
    successive radii; the moments of the offsets from the query point (count, sum, sum
    of products) are summed per shell and query, then accumulated over the shells, so
    that all radii cost one pass over the pairs."""
    indices = np.sort(np.asarray(indices))
    if len(indices) == 0:
        return {}
    rng = np.random.default_rng(seed)
    queries = points[rng.choice(len(points), min(QUERIES, len(points)), replace=False)]
    count, shells = len(queries), len(indices)
    radii = RADIUS_BASE ** indices.astype(float)
    pairs = cKDTree(queries).sparse_distance_matrix(
        cKDTree(points), radii[-1], output_type="ndarray"
    )
    rows = pairs["i"]
    cell = np.searchsorted(radii, pairs["v"]) * count + rows
    offsets = points[pairs["j"]] - queries[rows]
    cells = shells * count

    def summed(weights=None):
        return np.cumsum(np.bincount(cell, weights, cells).reshape(shells, count), axis=0)

    size = summed()
    first = np.stack([summed(offsets[:, i]) for i in range(3)], axis=2)
    second = np.stack([summed(offsets[:, i] * offsets[:, j]) for i, j in _UPPER], axis=2)
    out = {}
    for shell, k in enumerate(indices):
        enough = size[shell] >= MIN_NEIGHBOURS
        if enough.mean() >= 0.5:
            variation = surface_variation(
                size[shell, enough], first[shell, enough], second[shell, enough]
            )
            counts = np.histogram(np.sqrt(variation), BINS)[0]
            out[int(k)] = counts / counts.sum()
    return out


_UPPER = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def surface_variation(size: np.ndarray, first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """Surface variation ``(m,)`` of neighbourhoods from their moments: ``size (m,)``
    points, ``first (m, 3)`` the sum of their offsets, ``second (m, 6)`` the sums of the
    offsets' products in the order of ``_UPPER``."""
    mean = first / size[:, None]
    covariance = np.empty((len(size), 3, 3))
    for column, (i, j) in enumerate(_UPPER):
        covariance[:, i, j] = covariance[:, j, i] = (
            second[:, column] / size - mean[:, i] * mean[:, j]
        )
    values = np.linalg.eigvalsh(covariance)
    return np.clip(values[:, 0], 0.0, None) / np.maximum(values.sum(axis=1), TINY)


def distance(scan: dict, part: dict) -> float:
    """Mean over the radii of ``part``'s signature of the 1D earth mover's distance
    between the two distributions (in bins); 1 per radius the scan lacks."""
    total = 0.0
    for k, wanted in part.items():
        found = scan.get(k)
        total += 1.0 if found is None else float(np.abs(np.cumsum(found - wanted)).sum())
    return total / max(len(part), 1)
