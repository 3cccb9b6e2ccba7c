"""Tolerances, each named once: what it bounds, in what unit or relative to what."""

import math

DEFAULT_TOLERANCE = 1e-10  # energy below which a solve has converged (the spec's default)
RESIDUAL_FLOOR = 1e-9  # a constraint's residual at most this counts as satisfied, at least


def residual_limit(tolerance: float) -> float:
    """The residual under which a constraint counts as satisfied, for an energy
    ``tolerance``: its square root (one residual holding all the energy), but never
    below ``RESIDUAL_FLOOR``."""
    return max(math.sqrt(tolerance), RESIDUAL_FLOOR)
