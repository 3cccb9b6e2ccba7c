"""How a headless command tells its progress: to a ``Progress`` the caller gives.

The command line prints it on stderr (``assembly.cli.progress``); a batch's worker and
a Python caller pass ``SILENT``. A library function never prints.
"""

import contextlib
import time
from collections.abc import Callable, Iterator
from typing import Protocol

from assembly.solvers.result import Iteration

STAGE_SECONDS = 1.0  # a stage that takes longer than this is announced
ITERATION_LINES_PER_SECOND = 4  # of a long solve's iterations, at most


class Progress(Protocol):
    """Where a command's progress goes: ``line`` is told each line as it happens."""

    def line(self, text: str) -> None: ...


class Silent:
    """A ``Progress`` that keeps nothing."""

    def line(self, text: str) -> None:
        pass


SILENT = Silent()


@contextlib.contextmanager
def stage(progress: Progress, what: str) -> Iterator[None]:
    """Time a stage of a command; one line ``what: 1.2 s`` where it took over
    ``STAGE_SECONDS``."""
    began = time.perf_counter()
    yield
    seconds = time.perf_counter() - began
    if seconds > STAGE_SECONDS:
        progress.line(f"{what}: {seconds:.1f} s")


def steps(progress: Progress) -> Callable[[str], None]:
    """A callback for the steps of a long stage: each step ``what`` told as ``what: 2.1 s``
    (the time since the stage began), once the stage has taken ``STAGE_SECONDS``."""
    began = time.perf_counter()

    def tell(what: str) -> None:
        seconds = time.perf_counter() - began
        if seconds > STAGE_SECONDS:
            progress.line(f"{what}: {seconds:.1f} s")

    return tell


def iterations(progress: Progress) -> Callable[[Iteration], bool]:
    """A solver callback: each iteration's number, energy and gradient, once the solve
    has taken ``STAGE_SECONDS``, at most ``ITERATION_LINES_PER_SECOND`` lines a second.
    It never asks the solver to stop."""
    start = time.perf_counter()
    last = [start]
    count = [0]

    def callback(record: Iteration) -> bool:
        count[0] += 1
        now = time.perf_counter()
        if now - start > STAGE_SECONDS and now - last[0] > 1.0 / ITERATION_LINES_PER_SECOND:
            progress.line(
                f"  iteration {count[0]}: energy {record.energy:.3e}  "
                f"gradient {record.gradient_norm:.2e}"
            )
            last[0] = now
        return False

    return callback


def frames(progress: Progress, path: object) -> Callable[[int, int], None]:
    """A ``progress(done, total)`` callback for animations: a line at each quarter."""

    def callback(done: int, total: int) -> None:
        if done == total or done % max(1, total // 4) == 0:
            progress.line(f"animating {path}: {done}/{total} frames")

    return callback
