"""``assemble run SPEC``: solve a spec, print its summary."""

from argparse import Namespace

from assembly.cli.printing import print_summary
from assembly.pipeline import run
from assembly.pipeline.progress import Progress


def command(args: Namespace, progress: Progress) -> int:
    return print_summary(run.from_arguments(args, progress).summary, args.json)
