"""``assemble batch MANIFEST``: the jobs of a manifest on Dask; resumable."""

from argparse import Namespace

from assembly.pipeline import batch
from assembly.pipeline.progress import Progress


def command(args: Namespace, progress: Progress) -> int:
    summary = batch.from_arguments(args, progress).summary
    for line in summary.lines:
        print(line)
    print(f"wrote {args.output}/results.jsonl")
    return summary.exit_code
