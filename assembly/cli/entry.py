"""The ``assemble`` entry point: the command line is imported here, inside the guard,
so that Ctrl-C while its libraries load ends like Ctrl-C anywhere else: one line,
``interrupted``, and exit status 130."""

import os
import sys

from assembly.core.interrupts import watch_interrupts


def entry() -> None:
    """Run ``assemble`` with the process's arguments and exit with its status."""
    interrupted = watch_interrupts()
    try:
        from assembly.cli.main import main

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
