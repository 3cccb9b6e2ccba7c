"""``assemble``: parse, run the command's module, print; every failure one line.

Exit status: the command's ``Status`` (0 done, 1 done with a goal unmet), 2 bad input
(one line ``error: <file>: <where>: <what>`` on stderr, nothing written), 3 an internal
error (one line; ``--debug`` shows the traceback), 130 interrupted. A command's module,
and so its libraries, is imported only when it runs.
"""

import importlib
import sys
import warnings

from assembly.cli.progress import Stderr
from assembly.core.interrupts import watch_interrupts
from assembly.core.status import INTERNAL_ERROR, INTERRUPTED
from assembly.io.folders import release_folders
from assembly.pipeline.arguments import check_output, parser
from assembly.pipeline.failures import failure

COMMANDS = {
    name: f"assembly.cli.{name}"
    for name in ("run", "check", "fit", "spacetime", "motion", "identify", "batch", "view", "demo")
}
RERUN = " (rerun with --debug for the traceback)"


def main(argv: list[str] | None = None) -> int:
    """The command's exit status (see the module)."""
    args = parser().parse_args(argv)
    interrupted = watch_interrupts()
    try:
        with warnings.catch_warnings():
            if not args.debug:
                warnings.simplefilter("ignore")
            if interrupted:
                raise KeyboardInterrupt
            check_output(args)
            module = importlib.import_module(COMMANDS[args.command])
            if interrupted:  # a library swallowed the interrupt as it loaded
                raise KeyboardInterrupt
            status = module.command(args, Stderr())
            if interrupted:  # ... or as it loaded later, lazily: the command ran to its end
                raise KeyboardInterrupt
            return status
    except KeyboardInterrupt:
        if args.debug:
            raise
        print("interrupted", file=sys.stderr)
        return INTERRUPTED
    except Exception as error:  # noqa: BLE001 - one line, never a traceback, for any fault
        if args.debug:
            raise
        status, line = failure(error)
        if interrupted and status == INTERNAL_ERROR:  # a library wrapped the interrupt
            print("interrupted", file=sys.stderr)
            return INTERRUPTED
        print(line + (RERUN if status == INTERNAL_ERROR else ""), file=sys.stderr)
        return status
    finally:
        release_folders()
