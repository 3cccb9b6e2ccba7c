"""Writing a command's output folder: every file made first, then the folder cleared of
an earlier run's files and each written whole. A folder that cannot be one is bad input."""

import os
from collections.abc import Mapping
from pathlib import Path

from assembly.core.errors import InputError
from assembly.io.atomic import write_atomic
from assembly.io.folders import FolderBusy, fresh_folder


def check_output(path: str | Path) -> None:
    """Refuse an output folder that cannot be one (a file, below a file, in a folder
    that cannot be written) before any work is done: an ``InputError``."""
    folder = Path(path)
    for above in (folder, *folder.parents):
        if above.exists():
            if not above.is_dir():
                raise InputError(path, "-o", f"{above} is a file, not a folder")
            if not os.access(above, os.W_OK | os.X_OK):
                raise InputError(path, "-o", f"cannot write in {above}")
            return


def output_folder(path: str | Path) -> Path:
    """The output folder, made, locked and cleared of an earlier run's files; an
    ``InputError`` where it cannot be (a file, below a file, busy, not writable)."""
    try:
        return fresh_folder(path)
    except FolderBusy:
        raise InputError(path, "-o", "another run is writing into this folder") from None
    except OSError as error:
        raise InputError(path, "-o", error.strerror or str(error)) from None


def written(path: str | Path, files: Mapping[str, str | bytes]) -> Path:
    """Write ``files`` (``{name: text or bytes}``, all made before this is called) into
    the output folder ``path``; the folder."""
    folder = output_folder(path)
    for name, payload in files.items():
        write_atomic(folder / name, payload)
    return folder
