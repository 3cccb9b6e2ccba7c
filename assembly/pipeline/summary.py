"""What every command returns: one ``Summary`` of the same fields, whatever the command.

``report`` is what ``report.json`` holds, ``lines`` the summary the command line prints,
``status`` one ``Status`` (its ``exit_code`` is the command's exit status) and ``folder``
the output folder written, if any. A command's outcome (``assembly.pipeline.run.RunOutcome``
and the others) holds its ``Summary`` beside the objects it solved.
"""

from dataclasses import dataclass, field
from pathlib import Path

from assembly.core.status import Status
from assembly.io.reports import report_json

LISTED = 10  # parts, mates or ports named in a summary; report.json lists them all


@dataclass
class Summary:
    """The outcome of a command as ``report.json`` and the summary lines say it."""

    command: str
    status: Status
    report: dict = field(repr=False)
    lines: list[str] = field(default_factory=list)
    folder: Path | None = None

    @property
    def exit_code(self) -> int:
        return self.status.exit_code

    def to_json(self) -> str:
        """``report.json``'s text: indented, a constraint a line."""
        return report_json(self.report)

    def brief_report(self) -> str:
        """The summary lines, as the command line prints them."""
        return "\n".join(self.lines)


def plural(count: int, word: str) -> str:
    """``1 mate``, ``2 mates``."""
    return f"{count} {word}{'s' * (count != 1)}"


def listed(names: list[str]) -> str:
    """The first ``LISTED`` names, and `` ...`` where there are more."""
    return ", ".join(names[:LISTED]) + (" ..." if len(names) > LISTED else "")
