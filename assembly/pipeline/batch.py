"""Batches of jobs on Dask: ``assemble batch MANIFEST`` (SPEC, "Batch and identify").

A manifest lists ``[[jobs]]``, each a ``name`` (unique; its folder under the output
folder), a ``command`` (``run``, ``fit``, ``spacetime``, ``motion``, ``identify``) and
its ``args`` as on the command line, paths relative to the manifest. Jobs run on
``dask.distributed``: a ``LocalCluster`` of one single-threaded worker process per
core, or the scheduler at ``--scheduler``. Each job is the command's own pipeline
(``assembly.pipeline.jobs``) in a worker, its arguments parsed as the command line's
with input paths taken relative to the manifest, its output folder given as ``-o``; its
exit status and error line are kept, so that a failing job never stops the others.
``results.jsonl`` in the output folder gets one line per finished job, appended as jobs
finish: ``job``, ``command``, ``status`` (the job's report's, or
``error``), ``exit``, ``seconds``, key figures of its report, and ``error``. A rerun
skips the jobs recorded there, so that a killed batch resumes. Only paths and small
dicts cross processes; each worker reads its meshes and builds their trees once
(``assembly.core.part.load_mesh`` keeps them by file content).
"""

import json
import os
import time
from argparse import Namespace
from dataclasses import dataclass
from pathlib import Path

from assembly.core.errors import InputError
from assembly.core.status import Status
from assembly.io.folders import FolderBusy, lock_folder, release_folder
from assembly.pipeline.arguments import INPUTS, check_output
from assembly.pipeline.failures import failure
from assembly.pipeline.jobs import PIPELINES, outcome_of
from assembly.pipeline.options import checked_positive
from assembly.pipeline.progress import SILENT, Progress, steps
from assembly.pipeline.summary import LISTED, Summary, plural
from assembly.spec.checker import Checker, read_toml, show
from assembly.spec.kinds import check_kind

COMMANDS = tuple(PIPELINES)
FIGURES = ("energy", "iterations", "rms", "inliers", "objective", "dof_total", "fitted")


def read_manifest(path: str | Path) -> list[dict]:
    """The jobs of a manifest: ``[{"name", "command", "args"}]``; ``InputError`` otherwise."""
    path = Path(path)
    document = read_toml(path)
    check = Checker(path)
    check_kind(path, document, "batch")
    check.keys(document, {"jobs"}, "")
    jobs = document.get("jobs")
    if not isinstance(jobs, list) or not jobs:
        check.fail("jobs", "a manifest lists [[jobs]] entries")
    seen, out = set(), []
    for k, job in enumerate(jobs):
        where = f"jobs[{k}]"
        check.table(job, where)
        check.keys(job, {"name", "command", "args"}, where)
        name = job.get("name")
        if not isinstance(name, str) or not name or Path(name).name != name or name in {".", ".."}:
            check.fail(f"{where}.name", f"expected a folder name, got {show(name)}")
        if name in seen:
            check.fail(f"{where}.name", f"the name {name!r} is taken by an earlier job")
        seen.add(name)
        if job.get("command") not in COMMANDS:
            check.fail(
                f"{where}.command",
                f"unknown command {show(job.get('command'))}; known: {', '.join(COMMANDS)}",
            )
        args = job.get("args", [])
        if not isinstance(args, list) or not all(isinstance(a, str) for a in args):
            check.fail(f"{where}.args", "expected a list of strings")
        if any(a in ("-o", "--output") for a in args):
            check.fail(f"{where}.args", "the batch gives each job its -o")
        out.append({"name": name, "command": job["command"], "args": list(args)})
    return out


def run_job(job: dict, base: str, out: str) -> dict:
    """Run one job in this process: its arguments parsed as the command line's, its input
    paths taken relative to ``base`` (the manifest's folder), its output folder
    ``out/<name>``. Returns its ``results.jsonl`` record and never raises: whatever goes
    wrong is the record's ``error``, with the exit status the command would have."""
    from assembly.pipeline.arguments import parser

    began = time.perf_counter()
    record = {"job": job["name"], "command": job["command"]}
    folder = Path(out) / job["name"]
    try:
        args = parser(refusing=True).parse_args([job["command"], *job["args"], "-o", str(folder)])
        for name in INPUTS:
            given = getattr(args, name, None)
            if given is not None:
                setattr(args, name, Path(base) / given)
        check_output(args)
        summary = outcome_of(args).summary
    except Exception as error:  # noqa: BLE001 - a failing job must not stop the batch
        status, line = failure(error)
        record.update(exit=status, seconds=time.perf_counter() - began, status="error", error=line)
        return record
    except SystemExit as stop:  # ``-h`` or ``--version`` among a job's args
        record.update(exit=2, seconds=time.perf_counter() - began, status="error")
        record["error"] = f"error: {job['name']}: args: ended with exit status {stop.code}"
        return record
    finally:
        release_folder(folder)
    record.update(exit=summary.exit_code, seconds=time.perf_counter() - began)
    record["status"] = str(summary.status)
    record.update({k: summary.report[k] for k in FIGURES if k in summary.report})
    if job["command"] == "identify" and summary.report.get("candidates"):
        record["part"] = summary.report["candidates"][0]["part"]
    record["error"] = None
    return record


def recorded_records(results: Path) -> list[dict]:
    """The records in ``results.jsonl``, the first of each job; a line that is not a
    record (torn by a killed batch, or without a job's name and exit status) is none,
    and its job runs again."""
    if not results.is_file():
        return []
    out, seen = [], set()
    for line in results.read_text(errors="replace").splitlines():
        try:
            record = json.loads(line)
        except ValueError:
            continue
        if not (
            isinstance(record, dict)
            and isinstance(record.get("job"), str)
            and isinstance(record.get("exit"), int)
        ):
            continue
        name = record["job"]
        if name not in seen:
            seen.add(name)
            out.append(record)
    return out


def recorded(results: Path) -> set[str]:
    """Names of the jobs already in ``results.jsonl``."""
    return {record["job"] for record in recorded_records(results)}


def append(results: Path, record: dict) -> None:
    """Append one record as a line, flushed to disk before the next; a line torn by a
    killed batch is ended first, so that it stays a line of its own (and is skipped)."""
    torn = results.is_file() and results.stat().st_size and not results.read_bytes().endswith(b"\n")
    with open(results, "a", encoding="utf-8") as stream:
        stream.write(("\n" if torn else "") + json.dumps(record) + "\n")
        stream.flush()
        os.fsync(stream.fileno())


def lean_workers() -> dict:
    """Dask settings for the workers a batch starts: no statistical profiler (it samples
    the job's stack every 10 ms) and no ``MALLOC_TRIM_THRESHOLD_`` (which hands every
    large freed array back to the kernel, so that two workers side by side wait on page
    faults). 14 fits on 2 workers of a 2-core machine took 26 s of the jobs' own time
    with Dask's defaults and 19 s without these, against 16 s one after another."""
    import dask
    import distributed  # noqa: F401 - registers the distributed defaults

    environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ"))
    environ.pop("MALLOC_TRIM_THRESHOLD_", None)
    return {
        "distributed.worker.profile.enabled": False,
        "distributed.nanny.pre-spawn-environ": environ,
    }


def run_batch(
    manifest: str | Path,
    out: str | Path,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: Progress = SILENT,
) -> list[dict]:
    """Run the jobs of a manifest not yet in ``out/results.jsonl``; returns the records
    of this run, in the order they finished; ``progress`` is told each as it finishes."""
    import dask
    from dask.distributed import Client, LocalCluster, as_completed

    manifest = Path(manifest).resolve()
    jobs = read_manifest(manifest)
    out = Path(out).resolve()
    try:
        out.mkdir(parents=True, exist_ok=True)
        lock_folder(out)
    except FolderBusy:
        raise InputError(out, "-o", "another batch is writing into this folder") from None
    except OSError as error:
        raise InputError(out, "-o", error.strerror or str(error)) from None
    results = out / "results.jsonl"
    if results.exists() and not results.is_file():
        raise InputError(results, "-o", "results.jsonl is not a file; move it out of the way")
    done = recorded(results)
    pending = [job for job in jobs if job["name"] not in done]
    records: list[dict] = []
    if not pending:
        return records
    if scheduler is None:
        with dask.config.set(lean_workers()):
            cluster = LocalCluster(
                n_workers=workers or os.cpu_count() or 1,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
            )
        client = Client(cluster)
    else:
        cluster, client = None, Client(scheduler, timeout="10s")
    try:
        futures = [
            client.submit(run_job, job, str(manifest.parent), str(out), key=f"job-{job['name']}")
            for job in pending
        ]
        tell = steps(progress)
        for future in as_completed(futures):
            record = future.result()
            append(results, record)
            records.append(record)
            tell(f"job {record['job']} ({len(records)} of {len(pending)}), {record['status']}")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return records


@dataclass
class BatchOutcome:
    summary: Summary
    records: list[dict]  # this run's, in the order they finished


def run_manifest(
    manifest: str | Path,
    output: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: Progress = SILENT,
) -> BatchOutcome:
    """Run a manifest's jobs into ``output``; ``failed`` where any job of the batch
    (of this run or an earlier one) failed, else ``finished``."""
    checked_positive(manifest, "--workers", workers)
    jobs = read_manifest(manifest)
    records = run_batch(manifest, output, scheduler, workers, progress)
    everything = recorded_records(Path(output) / "results.jsonl")
    failed = [r["job"] for r in everything if r["exit"] != 0]
    status = Status.FAILED if failed else Status.FINISHED
    lines = [
        f"batch {manifest}: {plural(len(records), 'job')} run, {len(jobs) - len(records)} done "
        f"before, {len(failed)} of {len(everything)} failed"
        + (": " + ", ".join(failed[:LISTED]) if failed else "")
    ]
    report = {"command": "batch", "status": status, "jobs": len(jobs), "failed": failed}
    return BatchOutcome(Summary("batch", status, report, lines, Path(output)), records)


def from_arguments(args: Namespace, progress: Progress = SILENT) -> BatchOutcome:
    return run_manifest(
        args.manifest,
        args.output,
        scheduler=args.scheduler,
        workers=args.workers,
        progress=progress,
    )
