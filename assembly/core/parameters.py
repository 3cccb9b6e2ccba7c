"""Parameters of a part as unknowns: WFB87's "parameterized models".

A part whose dimensions are solved (a pipe's length, an elbow's angle) has a ``Shape``:
its parameters, and one frame beside its own, its *end*, whose place on the part
depends on them. Features at the far end of the part (an outlet port) are fixed in the
end frame, so that every term reads them as it reads any rigid feature; the problem
carries the end frame's pose and its derivatives with respect to the part's pose and
parameters by the chain rule.

Units inside: lengths in millimetres, angles in radians; ``Parameter.unit`` names the
unit of the spec and of the reports (``"mm"`` or ``"deg"``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from energies.tolerances import BOUND_ROUNDOFF

if TYPE_CHECKING:
    from assembly.core.part import Port


@dataclass(frozen=True)
class Parameter:
    """One dimension of a part: its value, bounds and the fitter's rounding step.

    ``value``, ``lower``, ``upper`` and ``step`` (``None``: never rounded) are in the
    units inside (mm, radians); ``free`` parameters are unknowns within the bounds.
    ``prefer`` holds the values to take where the constraints leave a choice (standard
    fittings' angles), within the bounds; ``start_given`` says whether ``value`` is a
    start the user chose (``False``: a default, the middle of the bounds).
    """

    name: str
    value: float
    unit: str  # "mm" | "deg"
    free: bool = False
    lower: float = -np.inf
    upper: float = np.inf
    step: float | None = None
    prefer: tuple[float, ...] = ()
    start_given: bool = True

    def shown(self, value: float | None = None) -> float:
        """A value (this one by default) in the unit of the spec."""
        value = self.value if value is None else value
        return float(np.degrees(value)) if self.unit == "deg" else float(value)

    def rounded(self, value: float) -> float:
        """``value`` rounded to the nearest multiple of ``step`` within the bounds."""
        if self.step is None:
            return value
        down = np.floor(value / self.step) * self.step
        choices = np.array([down, down + self.step])
        inside = choices[
            (choices >= self.lower - BOUND_ROUNDOFF) & (choices <= self.upper + BOUND_ROUNDOFF)
        ]
        if inside.size == 0:
            raise ValueError(f"no multiple of the step of {self.name} lies within its bounds")
        return float(inside[np.argmin(np.abs(inside - value))])


@dataclass(frozen=True)
class Shape:
    """The parameters of a part and the placement of its end frame.

    ``placement(values (m, k), constants (m, c)) -> (rotation (m, 3, 3), translation
    (m, 3), derivative (m, k, 6))`` gives ``part_from_end`` of ``m`` parts of one kind
    and, per parameter, the end frame's velocity in part coordinates: its origin's
    ``(dt/dq (3,), w (3,))``, with ``w`` the angular velocity (``dR/dq = [w]x R``).
    ``ends`` maps the names of the features fixed in the end frame to their value
    there (a ``Port``). ``field_fit``: never rounded; it takes up what rounding leaves.
    """

    parameters: tuple[Parameter, ...]
    placement: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
    constants: np.ndarray
    ends: dict[str, Port]
    field_fit: bool = False

    @property
    def names(self) -> tuple[str, ...]:
        """The parameters' names, in order."""
        return tuple(p.name for p in self.parameters)

    @property
    def values(self) -> np.ndarray:
        """``(k,)`` the parameters' values, in the units inside."""
        return np.array([p.value for p in self.parameters], dtype=float)

    def with_values(self, values: Iterable[float]) -> Shape:
        """The same shape at other values ``(k,)``."""
        return replace(
            self,
            parameters=tuple(
                replace(p, value=float(v)) for p, v in zip(self.parameters, values, strict=True)
            ),
        )
