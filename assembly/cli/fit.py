"""``assemble fit PART TARGET``: fit a part onto a target, print its summary."""

from argparse import Namespace

from assembly.cli.printing import print_summary
from assembly.pipeline import fit
from assembly.pipeline.progress import Progress


def command(args: Namespace, progress: Progress) -> int:
    return print_summary(fit.from_arguments(args, progress).summary, args.json)
