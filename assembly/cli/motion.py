"""``assemble motion SPEC|OUT``: fly the free parts of an assembly into place."""

from argparse import Namespace

from assembly.cli.printing import print_summary
from assembly.pipeline import motion
from assembly.pipeline.progress import Progress


def command(args: Namespace, progress: Progress) -> int:
    return print_summary(motion.from_arguments(args, progress).summary)
