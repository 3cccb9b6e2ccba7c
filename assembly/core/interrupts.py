"""Ctrl-C, known wherever it comes: a leaf module that imports nothing of the project.

``watch_interrupts`` counts every SIGINT, so that an interrupt that a library swallowed
or wrapped in another error as it loaded is still known; ``held_interrupts`` holds one
while native code runs that an exception must not unwind through.
"""

import signal
import threading
from contextlib import contextmanager

INTERRUPTS = []  # an entry per Ctrl-C this process has seen (``watch_interrupts``)
HELD = []  # an entry per ``held_interrupts`` block running: Ctrl-C then waits for its end


def watch_interrupts():
    """``INTERRUPTS``, which gets an entry at each Ctrl-C (SIGINT, raised as
    KeyboardInterrupt as Python does), so that an interrupt that a library swallowed or
    wrapped in another error as it loaded is still known; unwatched outside the main
    thread (a batch's worker)."""
    if threading.current_thread() is threading.main_thread():

        def on_interrupt(signum, frame):
            INTERRUPTS.append(signum)
            if not HELD:
                raise KeyboardInterrupt

        signal.signal(signal.SIGINT, on_interrupt)
    return INTERRUPTS


@contextmanager
def held_interrupts():
    """Hold Ctrl-C while native code runs that an exception must not unwind through
    (VTK rendering a frame: interrupted there, the process could end in a segmentation
    fault); an interrupt that came meanwhile is raised as the block ends."""
    seen = len(INTERRUPTS)
    HELD.append(True)
    try:
        yield
    finally:
        HELD.pop()
    if len(INTERRUPTS) > seen and not HELD:
        raise KeyboardInterrupt
