"""Output folders: made, locked while a command writes into them, cleared of an earlier
run's files, then written whole."""

import os
from pathlib import Path

# every file that a command of this tool writes into an output folder
WRITTEN = (
    "poses.json",
    "report.json",
    "assembly.glb",
    "assembly.png",
    "assembly.gif",
    "view.png",
    "fit.png",
    "fit.gif",
    "trajectory.csv",
    "trajectory.png",
    "trajectory.gif",
    "forces.png",
    "cutlist.csv",
    "bom.csv",
    "pipeline.pcf",
    "motion.glb",
    "motion.gif",
    "motion.csv",
)

_HELD: dict[
    Path, int
] = {}  # folder -> its open lock file, for this process's command (``release_folders``)


class FolderBusy(Exception):
    """Another process holds the lock of an output folder."""


def lock_folder(folder: str | os.PathLike[str]) -> None:
    """Hold ``folder``'s lock (``flock`` on the folder itself: no file is left in it)
    until ``release_folders``; ``FolderBusy`` where another run holds it."""
    import fcntl

    folder = Path(folder).resolve()
    if folder in _HELD:
        return
    handle = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(handle)
        raise FolderBusy(folder) from None
    _HELD[folder] = handle


def release_folder(folder: str | os.PathLike[str]) -> None:
    """Let go of one output folder, where this process holds it."""
    handle = _HELD.pop(Path(folder).resolve(), None)
    if handle is not None:
        os.close(handle)


def release_folders() -> None:
    """Let go of every output folder this process holds."""
    while _HELD:
        os.close(_HELD.popitem()[1])


def fresh_folder(folder: str | os.PathLike[str]) -> Path:
    """Make ``folder`` ready for one run: made where missing, locked for this command
    (``lock_folder``), and cleared of the files that earlier runs of this tool wrote
    there (``WRITTEN``; nothing else is touched).

    Raises ``NotADirectoryError`` where ``folder`` or a parent of it is a file.
    """
    folder = Path(folder)
    for above in (folder, *folder.parents):
        if above.exists() and not above.is_dir():
            raise NotADirectoryError(f"{above} is a file, not a folder")
    folder.mkdir(parents=True, exist_ok=True)
    lock_folder(folder)
    for name in WRITTEN:
        (folder / name).unlink(missing_ok=True)
    return folder
