"""Progress on stderr, a line as it happens."""

import sys
from typing import TextIO


class Stderr:
    """A ``Progress`` (``assembly.pipeline.progress``) that prints each line on a stream,
    stderr by default, flushed at once."""

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream

    def line(self, text: str) -> None:
        print(text, file=self.stream or sys.stderr, flush=True)
