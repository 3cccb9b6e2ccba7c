"""``assemble view OUT``: show the output folder of any command."""

from argparse import Namespace

from assembly.cli.printing import print_summary
from assembly.pipeline import view
from assembly.pipeline.progress import Progress


def command(args: Namespace, progress: Progress) -> int:
    return print_summary(view.from_arguments(args, progress).summary)
