"""What every solver returns, whatever the method."""

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from assembly.core.status import Status


class Termination(enum.Enum):
    """Why a run ended."""

    CONVERGED = "converged"  # energy below the tolerance, hard constraints satisfied
    STATIONARY = "stationary"  # a minimum with energy left: some constraints conflict
    SMALL_STEP = "small_step"  # no step makes progress any more
    MAX_ITERATIONS = "max_iterations"
    TIME_LIMIT = "time_limit"  # ``max_seconds`` passed: the best state so far
    STOPPED = "stopped"  # the callback asked to stop
    FAILED = "failed"  # the method itself failed (nlopt's error codes)

    @property
    def success(self) -> bool:
        """Whether the run converged."""
        return self is Termination.CONVERGED


@dataclass(frozen=True)
class Iteration:
    """One iterate: energy, scaled gradient norm, step length, hard constraint violation."""

    energy: float
    gradient_norm: float
    step: float
    violation: float
    state: Any = field(repr=False)


@dataclass
class SolveResult:
    """The outcome of ``solve``: the same fields for every method.

    ``state`` is the final state of the problem and ``poses`` its ``world_from_part``
    matrices (``None`` for problems that are not assemblies). ``residuals`` lists, per
    term added to the problem, the norm of each instance's residual. ``history`` holds
    every iterate from the start, the start included.
    """

    method: str
    termination: Termination
    message: str
    state: Any
    poses: dict[str, np.ndarray] | None
    initial_energy: float
    energy: float
    violation: float
    residuals: list[np.ndarray]
    iterations: int
    evaluations: int
    seconds: float
    history: list[Iteration]

    @property
    def success(self) -> bool:
        """Whether the run converged."""
        return self.termination.success

    @property
    def status(self) -> Status:
        """``converged``, ``conflicting`` or ``not_converged``, as report files say it."""
        if self.termination is Termination.CONVERGED:
            return Status.CONVERGED
        if self.termination is Termination.STATIONARY:
            return Status.CONFLICTING
        return Status.NOT_CONVERGED

    def brief_report(self) -> str:
        """One line: the method, how it ended, its counts and energies, and the message."""
        return (
            f"{self.method}: {self.termination.value} after {self.iterations} iterations "
            f"({self.evaluations} evaluations, {self.seconds:.3f} s); energy "
            f"{self.initial_energy:.3e} -> {self.energy:.3e}"
            + (f", constraint violation {self.violation:.1e}" if self.violation else "")
            + f". {self.message}"
        )

    def energies(self) -> np.ndarray:
        """``(iterations + 1,)`` energies of the history, for plots."""
        return np.array([record.energy for record in self.history])
