"""``assemble check SPEC``: validate a spec and count its freedoms; solves nothing."""

from argparse import Namespace

from assembly.cli.printing import print_summary
from assembly.pipeline import check
from assembly.pipeline.progress import Progress


def command(args: Namespace, progress: Progress) -> int:
    return print_summary(check.from_arguments(args, progress).summary)
