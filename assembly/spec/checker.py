"""Errors that name the file, the place and the problem, and the type checks that raise them."""

import difflib
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import rtoml


class SpecError(Exception):
    """A bad input: ``file: where: what``."""

    def __init__(self, file, where, what):
        super().__init__(f"{file}: {where}: {what}")
        self.file, self.where, self.what = str(file), where, what


def suggestion(word, choices):
    close = difflib.get_close_matches(str(word), list(choices), n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def show(value):
    text = repr(value)
    return text if len(text) < 40 else text[:37] + "..."


class Checker:
    """Type checks that name the file and the place."""

    def __init__(self, path):
        self.path = path

    def fail(self, where, what):
        raise SpecError(self.path, where, what)

    def number(self, value, where, positive=False, integer=False):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(where, f"expected a number, got {show(value)}")
        if not math.isfinite(value):
            self.fail(where, f"expected a finite number, got {value}")
        if integer and not isinstance(value, int):
            self.fail(where, f"expected a whole number, got {value}")
        if positive and value <= 0:
            self.fail(where, f"expected a positive number, got {value}")
        return value

    def vector(self, value, where, nonzero=False):
        if not isinstance(value, list) or len(value) != 3:
            self.fail(where, f"expected a list of 3 numbers, got {show(value)}")
        out = np.array([self.number(x, f"{where}[{i}]") for i, x in enumerate(value)], dtype=float)
        if nonzero and np.linalg.norm(out) < 1e-12:
            self.fail(where, "a direction must not have zero length")
        return out

    def boolean(self, value, where):
        if not isinstance(value, bool):
            self.fail(where, f"expected true or false, got {show(value)}")
        return value

    def table(self, value, where):
        if not isinstance(value, dict):
            self.fail(where, f"expected a table, got {show(value)}")
        return value

    def keys(self, table, allowed, where):
        if not table.keys() - allowed:
            return
        for key in (k for k in table if k not in allowed):
            self.fail(
                f"{where}.{key}" if where else key,
                f"unknown key {key!r}{suggestion(key, allowed)} "
                f"(known: {', '.join(sorted(allowed))})",
            )


def read_toml(path):
    """The TOML document of a file; a SpecError with its line when it does not parse.

    rtoml (compiled) reads it, ten times faster than ``tomllib`` on large specs; a file
    it refuses is read again by ``tomllib`` for the message.
    """
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise SpecError(path, "file", "not found") from None
    except (OSError, UnicodeDecodeError) as error:
        raise SpecError(path, "file", f"cannot read: {error}") from None
    try:
        return rtoml.loads(text)
    except rtoml.TomlParsingError:
        pass
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        message = str(error)
        found = re.search(r"\(at line (\d+), column (\d+)\)", message)
        where = f"line {found.group(1)}" if found else "file"
        what = re.sub(r"\s*\(at line.*\)", "", message)
        twice = re.match(r"Cannot declare \('parts', '([^']+)'\) twice", what)
        if twice:
            what = f"part {twice.group(1)!r} is declared twice (part names must be unique)"
        raise SpecError(path, where, f"invalid TOML: {what}") from None
