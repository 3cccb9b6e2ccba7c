"""``assemble demo [loop|closure|scan]``: a shipped assembly solved, rendered and
summarized: ``loop`` (the pipe loop, rendered and animated), ``closure`` (a rolling
offset cut to length, rendered with its cut lengths) and ``scan`` (a synthetic site
scan written into ``OUT/site/``, its two flanges found in it and the spool between
them cut to length with each cut's ±, rendered among the scan's points)."""

from argparse import Namespace
from pathlib import Path

from assembly.cli.printing import print_summary
from assembly.pipeline.progress import Progress, stage
from assembly.pipeline.run import run_spec
from assembly.pipeline.scan_site import write_site

MESHES = Path(__file__).resolve().parents[2] / "meshes"
SHIPPED = {"loop": "demo.toml", "closure": "closure.toml"}
SITE = "site"  # the folder of the scan demo's inputs, in the output folder


def command(args: Namespace, progress: Progress) -> int:
    shown = not args.no_render
    if args.demo == "scan":
        folder = Path(args.output) / SITE
        with stage(progress, f"wrote a scanned site into {folder}/"):
            spec, _ = write_site(folder)
    else:
        spec = MESHES / SHIPPED[args.demo]
    outcome = run_spec(
        spec,
        args.output,
        render=shown,
        animate=shown and args.demo == "loop",
        view=args.view,
        labels=args.labels or args.demo != "loop",
        progress=progress,
    )
    return print_summary(outcome.summary)
