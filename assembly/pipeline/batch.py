"""Batches of jobs on Dask: ``assemble batch MANIFEST`` (SPEC, "Batch and identify").

A manifest lists ``[[jobs]]``, each a ``name`` (unique; its folder under the output
folder), a ``command`` (``run``, ``fit``, ``spacetime``, ``motion``, ``identify``) and
its ``args`` as on the command line, paths relative to the manifest. Jobs run on
``dask.distributed``: a ``LocalCluster`` of one single-threaded worker process per
core, or the scheduler at ``--scheduler``. Each job is the command's own entry point
(``assembly.cli.app.main``) in a worker, in the manifest's folder, its output folder given
as ``-o``; its exit status and first error line are kept, so that a failing job never
stops the others. ``results.jsonl`` in the output folder gets one line per finished
job, appended as jobs finish: ``job``, ``command``, ``status`` (the job's report's, or
``error``), ``exit``, ``seconds``, key figures of its report, and ``error``. A rerun
skips the jobs recorded there, so that a killed batch resumes. Only paths and small
dicts cross processes; each worker reads its meshes and builds their trees once
(``assembly.core.part.load_mesh`` keeps them by file content).
"""

import contextlib
import io
import json
import os
import sys
import time
from pathlib import Path

from assembly.core.errors import InputError
from assembly.io.outputs import FolderBusy, lock_folder
from assembly.spec.checker import Checker, read_toml, show

COMMANDS = ("run", "fit", "spacetime", "motion", "identify")
FIGURES = ("energy", "iterations", "rms", "inliers", "objective", "dof_total", "fitted")


def read_manifest(path):
    """The jobs of a manifest: ``[{"name", "command", "args"}]``; ``InputError`` otherwise."""
    path = Path(path)
    document = read_toml(path)
    check = Checker(path)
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


def run_job(job, base, out):
    """Run one job in this process, in ``base``; returns its ``results.jsonl`` record,
    never raises: whatever goes wrong is the record's ``error``."""
    began = time.perf_counter()
    try:
        return _run_job(job, base, out)
    except Exception as error:  # noqa: BLE001 - a failing job must not stop the batch
        return {
            "job": job["name"],
            "command": job["command"],
            "exit": 3,
            "seconds": time.perf_counter() - began,
            "status": "error",
            "error": f"error: {type(error).__name__}: {error}",
        }


def _run_job(job, base, out):
    from assembly.cli import app as cli

    folder = Path(out) / job["name"]
    argv = [job["command"], *job["args"], "-o", str(folder)]
    errors, began = io.StringIO(), time.perf_counter()
    here = os.getcwd()
    try:
        os.chdir(base)
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(errors):
            try:
                status = cli.main(argv)
            except SystemExit as stop:  # argparse's, for bad arguments
                status = stop.code if isinstance(stop.code, int) else 2
            except Exception as error:  # noqa: BLE001 - a failing job must not stop the batch
                print(f"error: {type(error).__name__}: {error}", file=errors)
                status = 3
    finally:
        os.chdir(here)
    record = {"job": job["name"], "command": job["command"], "exit": int(status)}
    record["seconds"] = time.perf_counter() - began
    report = folder / "report.json"
    if status in (0, 1) and report.is_file():
        found = json.loads(report.read_text())
        record["status"] = found.get("status")
        record.update({k: found[k] for k in FIGURES if k in found})
        if job["command"] == "identify" and found.get("candidates"):
            record["part"] = found["candidates"][0]["part"]
        record["error"] = None
    else:
        lines = [line for line in errors.getvalue().splitlines() if line.strip()]
        record["status"] = "error"
        record["error"] = next((line for line in lines if line.startswith("error")), None) or (
            lines[-1] if lines else f"exit status {status}"
        )
    return record


def recorded_records(results):
    """The records in ``results.jsonl``, the first of each job (a torn line is none)."""
    if not results.is_file():
        return []
    out, seen = [], set()
    for line in results.read_text().splitlines():
        try:
            record = json.loads(line)
            name = record["job"]
        except (ValueError, KeyError, TypeError):
            continue
        if name not in seen:
            seen.add(name)
            out.append(record)
    return out


def recorded(results):
    """Names of the jobs already in ``results.jsonl``."""
    return {record["job"] for record in recorded_records(results)}


def append(results, record):
    """Append one record as a line, flushed to disk before the next; a line torn by a
    killed batch is ended first, so that it stays a line of its own (and is skipped)."""
    torn = results.is_file() and results.stat().st_size and not results.read_bytes().endswith(b"\n")
    with open(results, "a", encoding="utf-8") as stream:
        stream.write(("\n" if torn else "") + json.dumps(record) + "\n")
        stream.flush()
        os.fsync(stream.fileno())


def progress(done, total, failed, stream=sys.stderr):
    width = 30
    filled = int(width * done / max(total, 1))
    stream.write(
        f"\rbatch [{'#' * filled}{'.' * (width - filled)}] {done}/{total}"
        + (f", {failed} failed" if failed else "")
    )
    if done == total:
        stream.write("\n")
    stream.flush()


def lean_workers():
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


def run_batch(manifest, out, scheduler=None, workers=None):
    """Run the jobs of a manifest not yet in ``out/results.jsonl``; returns the records
    of this run, in the order they finished."""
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
    done = recorded(results)
    pending = [job for job in jobs if job["name"] not in done]
    total, finished, failed, records = len(pending), 0, 0, []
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
        progress(0, total, 0)
        for future in as_completed(futures):
            record = future.result()
            append(results, record)
            records.append(record)
            finished += 1
            failed += record["status"] == "error"
            progress(finished, total, failed)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return records
