"""The translation that lays a point set best onto a surface, for many rotations at once.

The target and each rotated point set are binned on one grid of cubic cells: the
target as the cells its surface samples fall in (weight 1) and their neighbours
(weight 1/2, so that a nearly right rotation still overlaps), a point set as counts
per cell. Their cross-correlation, computed by FFT, counts the points that land on or
near the surface for every shift by whole cells (the docking search of
Katchalski-Katzir et al. 1992). Its peak, refined to a fraction of a cell by a parabola
through its neighbours, gives the translation. The translation is global: it does not
depend on a starting position, so a partial scan, whose centroid is not the target's,
is placed as well as a whole copy.
"""

import numpy as np
import scipy.fft
from scipy import ndimage

CELLS = 13  # cells across the target's diagonal
# cells per side of a point set's window, centred on its median; points beyond are left out
WINDOW = 16
GRID = 32  # cells per side of the correlation: the target (16 with margins) and a window


class OverlapGrid:
    """The target's surface cells, transformed once for the correlations.

    Parameters
    ----------
    surface_points : (n, 3) float, samples of the target surface, target frame

    Attributes: ``cell``, the side of a cell (target units); ``origin (3,)``, the
    corner of cell ``(0, 0, 0)`` (target frame); ``spectrum``, the real FFT of the
    weighted surface cells ``(GRID, GRID, GRID // 2 + 1)``.
    """

    def __init__(self, surface_points: np.ndarray) -> None:
        self.cell = float(np.linalg.norm(np.ptp(surface_points, axis=0))) / CELLS or 1.0
        self.origin = surface_points.min(axis=0) - 1.5 * self.cell
        index = np.floor((surface_points - self.origin) / self.cell).astype(np.int64)
        occupied = np.zeros((GRID,) * 3, dtype=np.float32)
        occupied[tuple(index.T)] = 1.0  # within 1 + CELLS + 1/2 of the origin: no wrap
        near = ndimage.maximum_filter(occupied, size=3, mode="constant")
        self.spectrum = scipy.fft.rfftn(0.5 * (occupied + near), workers=-1)

    def translations(
        self, points: np.ndarray, rotations: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Best translation of the rotated points onto the surface, for each rotation.

        Parameters
        ----------
        points : (m, 3) float, part frame
        rotations : (K, 3, 3) float, target from part

        Returns
        -------
        translations : (K, 3) float, target frame, so that ``R p + t`` overlaps the
            surface
        overlap : (K,) float, the mean weight there over all ``m`` points (those outside
            the window weigh 0): 1 where all fall in surface cells, 0 where none is near
        """
        if len(points) == 0:
            raise ValueError("no points to place")
        rotated = np.einsum("kij,mj->kmi", rotations, points)
        corner = np.median(rotated, axis=1) - 0.5 * WINDOW * self.cell
        index = np.floor((rotated - corner[:, None]) / self.cell).astype(np.int64)
        inside = np.all((index >= 0) & (index < WINDOW), axis=2)
        flat = ((index[..., 0] * GRID + index[..., 1]) * GRID + index[..., 2]) + (
            np.arange(len(rotations))[:, None] * GRID**3
        )
        counts = np.bincount(flat[inside], minlength=len(rotations) * GRID**3)
        counts = counts.astype(np.float32).reshape((len(rotations),) + (GRID,) * 3)
        axes = (1, 2, 3)
        spectra = scipy.fft.rfftn(counts, axes=axes, workers=-1)
        correlation = scipy.fft.irfftn(
            np.conj(spectra) * self.spectrum, s=(GRID,) * 3, axes=axes, workers=-1
        )
        flat_peak = correlation.reshape(len(rotations), -1).argmax(axis=1)
        peak = np.stack(np.unravel_index(flat_peak, (GRID,) * 3), axis=1)
        shift = peak + _subcell(correlation, peak)
        shift = np.where(shift >= GRID / 2, shift - GRID, shift)
        overlap = correlation.reshape(len(rotations), -1)[np.arange(len(rotations)), flat_peak]
        return self.origin - corner + shift * self.cell, overlap / len(points)


def _subcell(correlation, peak):
    """Offsets ``(K, 3)`` in cells, within one half, of the parabola through each peak.

    ``correlation (K, GRID, GRID, GRID)``; ``peak (K, 3)`` integer cells of its maxima.
    """
    k = np.arange(len(peak))
    offsets = np.zeros(peak.shape)
    for axis in range(3):
        step = np.zeros(3, dtype=np.int64)
        step[axis] = 1
        below, above = (peak - step) % GRID, (peak + step) % GRID
        low = correlation[k, below[:, 0], below[:, 1], below[:, 2]]
        high = correlation[k, above[:, 0], above[:, 1], above[:, 2]]
        middle = correlation[k, peak[:, 0], peak[:, 1], peak[:, 2]]
        curvature = low - 2.0 * middle + high
        safe = np.where(curvature < 0, curvature, -1.0)
        offsets[:, axis] = np.clip(
            np.where(curvature < 0, 0.5 * (low - high) / safe, 0.0), -0.5, 0.5
        )
    return offsets
