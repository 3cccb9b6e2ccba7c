"""The ``assemble`` entry point: ``assembly.cli`` is imported here, inside the guard,
so that Ctrl-C while its libraries load ends like Ctrl-C anywhere else: one line,
``interrupted``, and exit status 130."""

import os
import signal
import sys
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


def entry():
    interrupted = watch_interrupts()
    try:
        from assembly.cli import main

        if interrupted:
            raise KeyboardInterrupt
        status = main()
    except BaseException as error:  # a library may wrap the interrupt as it loads
        if not (interrupted or isinstance(error, KeyboardInterrupt)):
            raise
        status = 130
        sys.stderr.write("interrupted\n")
    if status == 130:  # not through the interpreter's exit, which may end it by the signal
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)
    sys.exit(status)
