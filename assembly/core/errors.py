"""The library's error for bad input: a leaf module that imports nothing of the project.

Every refusal of an input names the file, the place in it and the problem, so that the
command line can print it as one line, ``error: <file>: <where>: <what>``, and a caller
of the library can read its parts.
"""

from os import PathLike

SHOWN_PATH = 120  # characters of a path an error line shows; longer ones are cut


class InputError(Exception):
    """A bad input: ``file: where: what``.

    Parameters
    ----------
    file : the file (or option, for a bad command-line value) that is wrong
    where : the place in it: a key path such as ``parts.bend.angle``, or an option
    what : the problem, and where one is known, the fix
    """

    def __init__(self, file: str | PathLike[str], where: str, what: str) -> None:
        shown = shown_path(file)
        super().__init__(f"{shown}: {where}: {what}")
        self.file, self.where, self.what = shown, where, what


def shown_path(path: object) -> str:
    """A path as an error line shows it: a NUL byte as ``\\0``, a name of more than
    ``SHOWN_PATH`` characters cut in its middle."""
    text = str(path).replace("\x00", "\\0")
    if len(text) <= SHOWN_PATH:
        return text
    return f"{text[: SHOWN_PATH // 2]}...{text[-SHOWN_PATH // 3 :]}"
