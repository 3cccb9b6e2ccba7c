"""Robust losses: functions of the squared residual ``s = |r|^2``, kept apart from the terms.

Each loss with scale ``c`` returns ``(rho(s), rho'(s))``; ``rho(s) ~ s`` for small
``s``, so a loss changes nothing near a good fit and caps the pull of outliers.
Minimized by iteratively reweighted least squares, a residual ``r`` gets the weight
``rho'(|r|^2)``.

- ``trivial``: ``rho = s``;
- ``huber``: ``s`` below ``c^2``, ``2 c sqrt(s) - c^2`` above (linear growth);
- ``cauchy``: ``c^2 log(1 + s / c^2)`` (logarithmic growth);
- ``truncated``: ``min(s, c^2)``, truncated least squares: residuals beyond ``c``
  carry no weight at all, and those within it count as in plain least squares.
"""

import numpy as np
import numpy.typing as npt


def trivial(s: npt.ArrayLike, scale: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(rho, rho')`` of plain least squares at squared norms ``s (...)``; no scale."""
    s = np.asarray(s, dtype=float)
    return s, np.ones_like(s)


def huber(s: npt.ArrayLike, scale: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Huber's ``(rho, rho')`` at squared norms ``s (...)``, ``scale`` a length (broadcast)."""
    s = np.asarray(s, dtype=float)
    c2 = scale * scale
    root = np.sqrt(np.maximum(s, c2))
    inside = s <= c2
    value = np.where(inside, s, 2.0 * scale * root - c2)
    slope = np.where(inside, 1.0, scale / root)
    return value, slope


def cauchy(s: npt.ArrayLike, scale: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cauchy's ``(rho, rho')`` at squared norms ``s (...)``, ``scale`` a length (broadcast)."""
    s = np.asarray(s, dtype=float)
    c2 = scale * scale
    return c2 * np.log1p(s / c2), 1.0 / (1.0 + s / c2)


def truncated(s: npt.ArrayLike, scale: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Truncated ``(rho, rho')`` at squared norms ``s (...)``, ``scale`` a length (broadcast)."""
    s = np.asarray(s, dtype=float)
    c2 = scale * scale
    return np.minimum(s, c2), (s <= c2).astype(float)


LOSSES = {"trivial": trivial, "huber": huber, "cauchy": cauchy, "truncated": truncated}


def robust_scale(residuals: npt.ArrayLike, floor: float) -> np.ndarray:
    """A scale from the data: 1.4826 times the median absolute residual, at least ``floor``.

    For Gaussian noise of standard deviation ``sigma`` this is ``sigma``; outliers
    below half of the data do not move it. ``residuals (..., m)`` gives one scale per
    row ``(...)``.
    """
    return np.maximum(1.4826 * np.median(np.abs(residuals), axis=-1), floor)
