"""Writing a command's output folder: every file made first, then the folder cleared of
an earlier run's files and each written whole. A folder that cannot be one is bad input."""

from collections.abc import Mapping
from pathlib import Path

from assembly.core.errors import InputError
from assembly.io.atomic import write_atomic
from assembly.io.folders import FolderBusy, fresh_folder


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
