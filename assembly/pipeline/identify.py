"""``identify``: which library part a scan is, and where; writes ``report.json``."""

from argparse import Namespace
from dataclasses import dataclass
from pathlib import Path

from assembly.fitting.identify import identify, library_of
from assembly.fitting.scans import Cloud
from assembly.io.reports import report_json
from assembly.pipeline.fit import surface_file
from assembly.pipeline.options import checked_positive, checked_samples
from assembly.pipeline.outputs import check_output, written
from assembly.pipeline.progress import SILENT, Progress, steps
from assembly.pipeline.summary import Summary

DEFAULT_CANDIDATES = 3
DEFAULT_SAMPLES = 2000


@dataclass
class IdentifyOutcome:
    summary: Summary
    library: list[tuple[str, Path]]


def identify_scan(
    scan_path: str | Path,
    library_path: str | Path,
    output: str | Path | None = None,
    *,
    k: int = DEFAULT_CANDIDATES,
    samples: int = DEFAULT_SAMPLES,
    progress: Progress = SILENT,
) -> IdentifyOutcome:
    """Fit a scan (a mesh or a point cloud) against a library (a folder of meshes or a
    TOML manifest); ``identified`` where one part fits it best, else ``ambiguous`` or
    ``unknown``. The ``k`` best are reported."""
    checked_positive(scan_path, "-k", k)
    if output is not None:
        check_output(output)
    scan = surface_file(scan_path)
    points = scan.points if isinstance(scan, Cloud) else None
    checked_samples(scan_path, samples, points)
    library = library_of(library_path)
    report = identify(
        scan.points if isinstance(scan, Cloud) else scan,
        library,
        k,
        samples,
        on_stage=steps(progress),
    )
    report.update(scan=str(scan_path), library_path=str(library_path))
    report["files"] = {
        "scan": str(Path(scan_path).resolve()),
        "candidates": {name: str(Path(path).resolve()) for name, path in library},
    }
    best = report["candidates"][0] if report["candidates"] else None
    lines = [
        f"identify {scan_path}: {report['status']}"
        + (
            f", {best['part']} ({best['inliers']:.1%} inliers, rms {best['rms']:.3g})"
            if best
            else ""
        )
        + f"; {report['screened']} of {report['library']} parts screened, {report['fitted']} "
        + f"fitted, {report['seconds']:.1f} s"
    ]
    for entry in report["candidates"][1:]:
        lines.append(
            f"  then {entry['part']}: {entry['inliers']:.1%} inliers, rms {entry['rms']:.3g}"
        )
    summary = Summary("identify", report["status"], report, lines)
    if output is not None:
        summary.folder = written(output, {"report.json": report_json(report)})
    return IdentifyOutcome(summary, library)


def from_arguments(args: Namespace, progress: Progress = SILENT) -> IdentifyOutcome:
    return identify_scan(
        args.scan, args.library, args.output, k=args.k, samples=args.samples, progress=progress
    )
