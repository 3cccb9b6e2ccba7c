"""Checks of the options a command is given, each refusal an ``InputError`` naming the
file the option applies to and the option."""

import math
from pathlib import Path

import numpy as np

from assembly.core.errors import InputError
from assembly.core.limits import MAX_ITERATIONS, MAX_MAGNITUDE, MAX_SAMPLES, MIN_SAMPLES


def checked_seconds(path: str | Path, seconds: float | None) -> float | None:
    """``seconds`` (``--max-seconds``) as a float, or None where not given; an
    ``InputError`` on ``path`` unless positive and finite."""
    if seconds is None:
        return None
    if not (math.isfinite(seconds) and 0 < seconds <= MAX_MAGNITUDE):
        raise InputError(path, "--max-seconds", f"expected a positive number, got {seconds}")
    return float(seconds)


def checked_positive(path: str | Path, option: str, value: float | None) -> None:
    """An ``InputError`` on ``path`` unless ``value`` (of ``option``) is None or positive."""
    if value is not None and not value > 0:
        raise InputError(path, option, f"expected a positive number, got {value}")


def checked_iterations(path: str | Path, count: int) -> int:
    """``--max-iterations``: 1 to ``MAX_ITERATIONS``."""
    if not 0 < count <= MAX_ITERATIONS:
        raise InputError(path, "--max-iterations", f"expected 1 to {MAX_ITERATIONS}, got {count}")
    return count


def checked_samples(path: str | Path, samples: int, points: np.ndarray | None) -> None:
    """An ``InputError`` unless ``--samples`` lies in ``MIN_SAMPLES..MAX_SAMPLES`` and a
    scan given as ``points (n, 3)`` has at least ``MIN_SAMPLES`` of them."""
    if not MIN_SAMPLES <= samples <= MAX_SAMPLES:
        raise InputError(
            path, "--samples", f"expected {MIN_SAMPLES} to {MAX_SAMPLES:,}, got {samples}"
        )
    if points is not None and len(points) < MIN_SAMPLES:
        raise InputError(
            path, "points", f"{len(points)} points; a fit needs at least {MIN_SAMPLES}"
        )


def checked_snap(path: str | Path, snap: float | None) -> float | None:
    """``--snap``: a distance from 0 to ``MAX_MAGNITUDE``."""
    if snap is not None and not 0 <= snap <= MAX_MAGNITUDE:
        raise InputError(
            path, "--snap", f"expected a distance from 0 to {MAX_MAGNITUDE:g}, got {snap}"
        )
    return snap
