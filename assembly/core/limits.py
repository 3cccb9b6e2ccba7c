"""The documented limits of what an input may hold (README, "Limits"): past them a
spec, a mesh or an option is refused with one line rather than run into round-off,
memory or time that no user meant."""

import errno
import os
import stat

MAX_MAGNITUDE = 1e15  # of any number or coordinate, in its units: past it no tolerance holds
MAX_DEGREES = 1e6  # of an angle given in degrees
MAX_SPEC_BYTES = 64 * 2**20
MAX_MESH_BYTES = 2 * 2**30
MAX_NESTING = 64  # arrays and tables within each other in a spec
MAX_SAMPLES = 1_000_000  # points sampled or fitted, per part or scan
MIN_SAMPLES = 100  # points fitted: fewer sit on any surface, and cannot tell parts apart
MAX_ITERATIONS = 1_000_000  # of any minimizer
MAX_STEPS = 1e12  # multiples of a free parameter's step within its bounds
MAX_EXPLODE = (
    100.0  # motion's start distance, in part sizes: farther, a path's samples swamp memory
)
MAX_TIME_SAMPLES = 1_000_000  # of a flight (0.6 GB and 7 s for a rest-to-rest one)
GLOBAL_SECONDS = 20.0  # the time limit of nlopt's global algorithms where none is given

_OS_PROBLEMS: dict[int | None, str] = {
    errno.ENOENT: "file not found",
    errno.ENOTDIR: "file not found",
    errno.ENAMETOOLONG: "the file name is too long",
    errno.ELOOP: "a loop of symbolic links",
    errno.EACCES: "permission denied",
}


def file_problem(path: str | os.PathLike[str], largest: int = MAX_MESH_BYTES) -> str | None:
    """Why ``path`` cannot be read as an input file (a short phrase), or ``None``: a NUL
    byte, a name too long, a loop of links, a folder, a device or FIFO, or more than
    ``largest`` bytes."""
    text = os.fspath(path)
    if "\x00" in text:
        return "the path holds a NUL byte"
    try:
        found = os.stat(text)
    except OSError as error:
        return _OS_PROBLEMS.get(error.errno, error.strerror or str(error))
    if stat.S_ISDIR(found.st_mode):
        return "a folder, not a file"
    if not stat.S_ISREG(found.st_mode):
        return "not a regular file (a device, a FIFO or a socket)"
    if found.st_size > largest:
        return f"larger than {largest / 2**20:.0f} MiB"
    return None
