"""``assemble demo [loop|closure]``: a shipped assembly solved, rendered and summarized:
``loop`` (the pipe loop, rendered and animated) and ``closure`` (a rolling offset cut to
length, rendered with its cut lengths)."""

from argparse import Namespace
from pathlib import Path

from assembly.cli.printing import print_summary
from assembly.pipeline.arguments import DEMOS
from assembly.pipeline.progress import Progress
from assembly.pipeline.run import run_spec

MESHES = Path(__file__).resolve().parents[2] / "meshes"


def command(args: Namespace, progress: Progress) -> int:
    shown = not args.no_render
    closure = args.demo == "closure"
    outcome = run_spec(
        MESHES / DEMOS[args.demo],
        args.output,
        render=shown,
        animate=shown and not closure,
        view=args.view,
        labels=args.labels or closure,
        progress=progress,
    )
    return print_summary(outcome.summary)
