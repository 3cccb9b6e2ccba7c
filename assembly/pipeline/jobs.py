"""The pipeline of each command a batch job may run, by name; a command's module is
imported only when a job runs it, so that a worker pays for its own libraries alone."""

import importlib
from argparse import Namespace
from typing import Any

from assembly.pipeline.progress import SILENT, Progress

PIPELINES = {
    "run": "assembly.pipeline.run",
    "fit": "assembly.pipeline.fit",
    "spacetime": "assembly.pipeline.flight",
    "motion": "assembly.pipeline.motion",
    "identify": "assembly.pipeline.identify",
}


def outcome_of(args: Namespace, progress: Progress = SILENT) -> Any:
    """The outcome of a parsed job (``arguments.parser``): its pipeline's
    ``from_arguments``. Every outcome has a ``summary``."""
    module = importlib.import_module(PIPELINES[args.command])
    return module.from_arguments(args, progress)
