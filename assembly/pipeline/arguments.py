"""The commands' arguments: one grammar for the command line and for a batch manifest's
``args``, so that a job reads as the command it runs. Nothing here imports a solver or a
mesh library: ``assemble --help`` loads only this."""

import argparse
import sys
from pathlib import Path
from typing import NoReturn

from assembly.core.errors import InputError
from assembly.core.limits import file_problem
from assembly.io.folders import WRITTEN
from assembly.viz import VIEWS

DEMOS = ("loop", "closure", "scan")
METHODS = "newton (default), cg, sd, sqp or nlopt:<ALGORITHM>"
INPUTS = ("spec", "part", "target", "scan", "library", "manifest")  # the options naming inputs


def _pictures(command: argparse.ArgumentParser) -> None:
    """The options of every command that draws the parts."""
    command.add_argument("--view", choices=VIEWS, default="iso", help="camera direction")
    command.add_argument("--labels", action="store_true", help="name every part in pictures")


def _output(command: argparse.ArgumentParser) -> None:
    command.add_argument(
        "-o",
        "--output",
        default="out",
        help="the output folder (default: out, in the current folder)",
    )


def _outputs(command: argparse.ArgumentParser, picture: str, animation: str) -> None:
    """The options every solving command shares: output folder, pictures, JSON report."""
    _output(command)
    command.add_argument("--render", action="store_true", help=f"also write {picture}")
    command.add_argument("--animate", action="store_true", help=f"also write {animation}")
    command.add_argument("--json", action="store_true", help="print the report as JSON")


def _max_seconds(command: argparse.ArgumentParser, what: str) -> None:
    command.add_argument("--max-seconds", type=float, help=f"end {what} past this time")


class CommandLine(argparse.ArgumentParser):
    """The command line's parser: bad arguments end in one line, ``error: <command>:
    <what>``, pointing at the command's ``--help``, and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"error: {self.prog}: {message} (see {self.prog} --help)\n")


class Refusing(argparse.ArgumentParser):
    """A parser that raises an ``InputError`` for bad arguments, where the command line's
    prints and exits: a batch's job must neither print nor exit."""

    def error(self, message: str) -> NoReturn:
        raise InputError("args", self.prog, message)


def parser(refusing: bool = False) -> argparse.ArgumentParser:
    """The grammar of ``assemble`` and its commands; with ``refusing``, bad arguments
    raise an ``InputError`` (``Refusing``) instead of exiting."""
    kind = Refusing if refusing else CommandLine
    top = kind(prog="assemble", description="Place rigid parts by constraints.")
    top.add_argument("--debug", action="store_true", help="show tracebacks")
    top.add_argument("--version", action=Version, nargs=0, help="print the version and exit")
    sub = top.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="solve a spec and write poses, report and scene")
    check = sub.add_parser("check", help="validate a spec, count freedoms; solves nothing")
    for p in (run, check):
        p.add_argument("spec", type=Path)
        p.add_argument("--method", help=METHODS)
        p.add_argument("--snap", type=float, help="mate nearby opposed ports within this distance")
    _max_seconds(run, "each solve, with its best state,")
    _outputs(run, "assembly.png", "assembly.gif")
    _pictures(run)
    fit = sub.add_parser(
        "fit", help="fit a part (a mesh or a point cloud) onto a target (mesh or point cloud)"
    )
    fit.add_argument("part", type=Path)
    fit.add_argument("target", type=Path)
    _outputs(fit, "fit.png", "fit.gif")
    fit.add_argument("--view", choices=VIEWS, default="iso", help="camera direction")
    fit.add_argument("--method", default="newton", help=METHODS)
    fit.add_argument("--samples", type=int, default=10_000, help="of the part (10000)")
    fit.add_argument(
        "--loss", choices=["truncated", "huber", "cauchy", "none"], default="truncated"
    )
    fit.add_argument("--trim", type=float, default=0.0, help="ignore this worst fraction")
    fit.add_argument(
        "--inlier-distance",
        type=float,
        help="a sample this near the target is an inlier (default 1%% of its diagonal)",
    )
    fit.add_argument(
        "--min-inliers", type=float, help="status poor_fit (exit 1) below this share (0.5)"
    )
    _max_seconds(fit, "the fit, with its best pose,")
    spacetime = sub.add_parser("spacetime", help="least-force particle trajectory (spacetime)")
    spacetime.add_argument("spec", type=Path)
    _outputs(spacetime, "trajectory.png and forces.png", "trajectory.gif")
    spacetime.add_argument("--max-iterations", type=int, default=50, help="of the SQP (50)")
    _max_seconds(spacetime, "the search, with its best path,")
    motion = sub.add_parser("motion", help="fly the parts of a spec into place")
    motion.add_argument("spec", type=Path, help="a spec, or the output folder of a run")
    _output(motion)
    motion.add_argument(
        "--explode", type=float, default=2.0, help="start distance, in part sizes (2)"
    )
    motion.add_argument(
        "--from-layout", action="store_true", help="start from the spec's rough poses"
    )
    motion.add_argument("--floor", type=float, help="a height (world z) every path keeps above")
    motion.add_argument("--no-render", action="store_true", help="write no motion.gif")
    _max_seconds(motion, "the solve and the paths, with their best states,")
    identify = sub.add_parser("identify", help="which library part a scan is, and where")
    identify.add_argument("scan", type=Path, help="a mesh or a point cloud")
    identify.add_argument("library", type=Path, help="a folder of meshes or a TOML manifest")
    _output(identify)
    identify.add_argument("-k", type=int, default=3, help="candidates to report (3)")
    identify.add_argument("--samples", type=int, default=2000, help="scan points fitted (2000)")
    batch = sub.add_parser("batch", help="run the jobs of a manifest on Dask; resumable")
    batch.add_argument("manifest", type=Path)
    _output(batch)
    batch.add_argument("--scheduler", help="the address of a running Dask scheduler")
    batch.add_argument("--workers", type=int, help="local worker processes (one per core)")
    view = sub.add_parser("view", help="show an output folder (a PNG without a display)")
    view.add_argument("folder", type=Path)
    _pictures(view)
    demo = sub.add_parser("demo", help="solve and render a shipped assembly")
    demo.add_argument(
        "demo",
        nargs="?",
        default="loop",
        choices=DEMOS,
        help="loop: the pipe loop (default); closure: a rolling offset cut to length; "
        "scan: a spool cut to fit two flanges found in a site scan",
    )
    _output(demo)
    demo.add_argument("--no-render", action="store_true", help="solve and write, draw nothing")
    _pictures(demo)
    for p in (run, check, fit, spacetime, motion, identify, batch, view, demo):
        # SUPPRESS: the subcommand's flag must not overwrite the one given before it
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS)
    return top


class Version(argparse.Action):
    """``--version``: the version is looked up only when it is asked for, since reading
    the package's metadata costs more than the rest of ``--help``."""

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: object,
        option_string: str | None = None,
    ) -> None:
        sys.stdout.write(f"{parser.prog} {version()}\n")
        parser.exit()


def version() -> str:
    """The installed version of the package."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed

    try:
        return installed("assembly-solver")
    except PackageNotFoundError:
        return "unknown (not installed)"


def check_output(args: argparse.Namespace) -> None:
    """An ``InputError``, before any work, where ``args.output`` cannot be an output
    folder: an empty name (``-o .`` says the current folder), a NUL byte, a name too
    long, or a folder whose writing would overwrite or clear an input (a file of
    ``WRITTEN``'s names in it, or, for ``motion OUT``, the run folder it reads)."""
    output = getattr(args, "output", None)
    if output is None:
        return
    if not str(output):
        raise InputError("-o", "-o", "an empty folder name; give -o . for the current folder")
    problem = file_problem(output)
    if problem in ("the path holds a NUL byte", "the file name is too long"):
        raise InputError(output, "-o", problem)
    try:
        out = Path(output).resolve()
        for name in INPUTS:
            given = getattr(args, name, None)
            if given is None:
                continue
            found = Path(given).resolve()
            run_folder = name == "spec" and found == out  # ``motion OUT``: its run's outputs
            if run_folder or (found.parent == out and found.name in WRITTEN):
                raise InputError(given, "-o", f"writing into {output} would overwrite this input")
    except (OSError, RuntimeError, ValueError):  # a path that cannot be resolved: its command says
        return
