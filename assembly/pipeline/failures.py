"""A failure as the user reads it: one line and an exit status, for the command line and
for a batch's record alike."""

from assembly.core.errors import InputError, shown_path
from assembly.core.status import BAD_INPUT, INTERNAL_ERROR

SHOWN_CHARACTERS = 200  # of an internal error's message


def failure(error: Exception) -> tuple[int, str]:
    """``(exit status, line)`` of an exception that ended a command: bad input (an
    ``InputError``, or an ``OSError`` while writing: a disk full or read-only) is exit 2,
    any other fault exit 3."""
    if isinstance(error, InputError):
        return BAD_INPUT, f"error: {error}"
    if isinstance(error, OSError):
        where = shown_path(error.filename) if error.filename else "output"
        return BAD_INPUT, f"error: {where}: cannot write: {error.strerror or error}"
    text = " ".join(str(error).split())[:SHOWN_CHARACTERS]
    return INTERNAL_ERROR, f"error: internal error: {type(error).__name__}: {text}"
