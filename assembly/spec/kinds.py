"""Which command a TOML input is for, told by its top-level keys, so that an input given
to another command is refused with the command that takes it."""

from pathlib import Path

from assembly.core.errors import InputError

SIGNS = {  # top-level keys that only this command's input has
    "run": frozenset({"parts"}),
    "spacetime": frozenset({"particle", "time"}),
    "batch": frozenset({"jobs"}),
}
DESCRIBED = {
    "run": "an assembly spec",
    "spacetime": "a spacetime spec",
    "batch": "a batch manifest",
}


def kind_of(document: dict) -> str | None:
    """The command whose input ``document`` (a parsed TOML table) is, or None."""
    found = [command for command, signs in SIGNS.items() if document.keys() & signs]
    return found[0] if len(found) == 1 else None


def check_kind(path: str | Path, document: dict, command: str) -> None:
    """An ``InputError`` where ``document``, read for ``command`` (one of ``SIGNS``), is
    plainly another command's input: it names that command."""
    other = kind_of(document)
    if other is None or other == command:
        return
    raise InputError(
        path,
        "file",
        f"{DESCRIBED[other]}, not {DESCRIBED[command]}; give it to `assemble {other}`",
    )
