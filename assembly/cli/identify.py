"""``assemble identify SCAN LIBRARY``: which library part a scan is, and where."""

from argparse import Namespace

from assembly.cli.printing import print_summary
from assembly.pipeline import identify
from assembly.pipeline.progress import Progress


def command(args: Namespace, progress: Progress) -> int:
    return print_summary(identify.from_arguments(args, progress).summary)
