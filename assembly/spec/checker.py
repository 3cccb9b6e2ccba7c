"""Errors that name the file, the place and the problem, and the type checks that raise them."""

import difflib
import math
import re
import tomllib
from collections.abc import Iterable, Set
from pathlib import Path
from typing import NoReturn

import numpy as np
import rtoml

from assembly.core.errors import InputError
from assembly.core.limits import MAX_MAGNITUDE, MAX_NESTING, MAX_SPEC_BYTES, file_problem
from energies.tolerances import MIN_DIRECTION_LENGTH


def suggestion(word: object, choices: Iterable[str]) -> str:
    """The hint ``"; did you mean '...'?"`` for the one of ``choices`` closest to
    ``word``, or ``""`` where none is close."""
    close = difflib.get_close_matches(str(word), list(choices), n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def show(value: object) -> str:
    """A value as an error line shows it: its ``repr``, cut short past 40 characters."""
    text = repr(value)
    return text if len(text) < 40 else text[:37] + "..."


class Checker:
    """Type checks that name the file and the place.

    Each check returns the value it checked, or raises ``InputError`` naming ``path``,
    the key path ``where`` in the file (``"parts.bend.position"``) and what is wrong.

    Parameters
    ----------
    path : the file that the values come from
    """

    def __init__(self, path: str | Path) -> None:
        self.path = path

    def fail(self, where: str, what: str) -> NoReturn:
        """Raise the ``InputError`` of this file at ``where``."""
        raise InputError(self.path, where, what)

    def number(
        self,
        value: object,
        where: str,
        positive: bool = False,
        integer: bool = False,
        limit: float = MAX_MAGNITUDE,
    ) -> int | float:
        """A finite number (not a boolean) of at most ``limit`` in size; where asked, a
        whole one, a positive one."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(where, f"expected a number, got {show(value)}")
        if not math.isfinite(value):
            self.fail(where, f"expected a finite number, got {value}")
        if abs(value) > limit:
            self.fail(where, f"expected at most {_amount(limit)} in size, got {_amount(value)}")
        if integer and not isinstance(value, int):
            self.fail(where, f"expected a whole number, got {value}")
        if positive and value <= 0:
            self.fail(where, f"expected a positive number, got {value}")
        return value

    def vector(
        self, value: object, where: str, nonzero: bool = False, limit: float = MAX_MAGNITUDE
    ) -> np.ndarray:
        """``(3,) float`` of a list of 3 numbers, each at most ``limit`` in size; where
        ``nonzero``, at least ``MIN_DIRECTION_LENGTH`` long (a direction)."""
        if not isinstance(value, list) or len(value) != 3:
            self.fail(where, f"expected a list of 3 numbers, got {show(value)}")
        out = np.array(
            [self.number(x, f"{where}[{i}]", limit=limit) for i, x in enumerate(value)],
            dtype=float,
        )
        if nonzero and np.linalg.norm(out) < MIN_DIRECTION_LENGTH:
            self.fail(where, "a direction must not have zero length")
        return out

    def boolean(self, value: object, where: str) -> bool:
        """``true`` or ``false``."""
        if not isinstance(value, bool):
            self.fail(where, f"expected true or false, got {show(value)}")
        return value

    def text(self, value: object, where: str) -> str:
        """A string."""
        if not isinstance(value, str):
            self.fail(where, f"expected text, got {show(value)}")
        return value

    def table(self, value: object, where: str) -> dict:
        """A table (a dict)."""
        if not isinstance(value, dict):
            self.fail(where, f"expected a table, got {show(value)}")
        return value

    def keys(self, table: dict, allowed: Set[str], where: str) -> None:
        """Refuse the first key of ``table`` that is not ``allowed``, with the nearest
        allowed one as a hint."""
        if not table.keys() - allowed:
            return
        for key in (k for k in table if k not in allowed):
            self.fail(
                f"{where}.{key}" if where else key,
                f"unknown key {key!r}{suggestion(key, allowed)} "
                f"(known: {', '.join(sorted(allowed))})",
            )


def nesting(value: object, depth: int = 0) -> int:
    """The depth of arrays and tables within each other in a parsed document, up to
    ``MAX_NESTING + 1``."""
    if depth > MAX_NESTING or not isinstance(value, (list, dict)):
        return depth
    items = value.values() if isinstance(value, dict) else value
    return max((nesting(item, depth + 1) for item in items), default=depth + 1)


def read_toml(path: str | Path) -> dict:
    """The TOML document of a file; a InputError with its line when it does not parse.

    rtoml (compiled) reads it, ten times faster than ``tomllib`` on large specs; a file
    it refuses is read again by ``tomllib`` for the message. A document nested deeper
    than ``MAX_NESTING`` is refused.
    """
    path = Path(path)
    problem = file_problem(path, MAX_SPEC_BYTES)
    if problem:
        raise InputError(path, "file", problem)
    try:
        text = path.read_bytes().decode("utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(path, "file", f"cannot read: {error}") from None
    try:
        document = rtoml.loads(text)
    except rtoml.TomlParsingError:
        document = None
    except RecursionError:
        raise InputError(path, "file", f"nested deeper than {MAX_NESTING}") from None
    if document is None:
        try:
            document = tomllib.loads(text)
        except RecursionError:
            raise InputError(path, "file", f"nested deeper than {MAX_NESTING}") from None
        except tomllib.TOMLDecodeError as error:
            message = str(error)
            found = re.search(r"\(at line (\d+), column (\d+)\)", message)
            where = f"line {found.group(1)}" if found else "file"
            what = re.sub(r"\s*\(at line.*\)", "", message)
            twice = re.match(r"Cannot declare \('parts', '([^']+)'\) twice", what)
            if twice:
                what = f"part {twice.group(1)!r} is declared twice (part names must be unique)"
            raise InputError(path, where, f"invalid TOML: {what}") from None
    if nesting(document) > MAX_NESTING:
        raise InputError(path, "file", f"nested deeper than {MAX_NESTING}")
    return document


def _amount(value):
    """A number for an error line: an integer in full up to 1e9, else in three digits."""
    if float(value).is_integer() and abs(value) < 1e9:
        return f"{int(value):,}"
    return f"{value:.3g}"
