"""``assemble spacetime SPEC``: the least-force flight of a particle."""

from argparse import Namespace

from assembly.cli.printing import print_summary
from assembly.pipeline import flight
from assembly.pipeline.progress import Progress


def command(args: Namespace, progress: Progress) -> int:
    return print_summary(flight.from_arguments(args, progress).summary, args.json)
