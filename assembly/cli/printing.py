"""What every command prints on stdout: its summary lines and the folder it wrote, or
with ``--json`` its report."""

from assembly.pipeline.summary import Summary


def print_summary(summary: Summary, as_json: bool = False) -> int:
    """Print a command's outcome; its exit status."""
    if as_json:
        print(summary.to_json(), end="")
    else:
        for line in summary.lines:
            print(line)
        if summary.folder is not None:
            print(f"wrote {summary.folder}/")
    return summary.exit_code
