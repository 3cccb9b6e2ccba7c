"""Fuzz every command of ``assemble`` with hostile inputs, each in a process of its own.

    python scripts/fuzz.py [--inputs 2000] [--seed 0] [--limit 60] [--jobs 2]

The inputs (``tests/robustness/hostile.py``), by share: mutated specs of every
constraint type of both spec formats through ``check`` and ``run`` (the CLI tests'
chain, the docs' spec of every constraint and its parameterized route, the closure
demo) and ``spacetime`` (the README's flight, and one with every constraint type);
``fit`` and ``identify`` given hostile meshes (NaN, huge or collapsed vertices, flat,
scaled 1e-9..1e9 crossed with offsets up to 1e16) and garbage in every format read
(STL, OBJ, PLY, OFF, GLB, NPY, XYZ, PTS, LAS, LAZ: emptied, random, a valid head
before random bytes, cut short, bytes replaced), damaged libraries; ``motion`` of
mutated specs and of damaged run folders; ``view`` of every command's output folder
damaged (a file garbled, deleted, made a folder, its JSON mutated); ``batch`` of
mutated manifests and over damaged ``results.jsonl``; ``demo``; and hostile option
values throughout. Each run must keep the property of ``hostile.kept`` within
``--limit`` seconds. Printed: the counts by outcome, and each run that broke the
property with its reason, input kept under ``--keep``.

Each run is a child forked from this process once it has imported every module of
the project, so that a run costs its own work rather than the imports: the child sets
``sys.argv`` and calls ``assembly.cli.entry.entry``, the entry point of ``assemble``, with
its standard output and error sent to files, and is killed past ``--limit``. With
``--spawn`` each run is a fresh ``python -m assembly.cli`` instead. ``--jobs`` runs at a
time, each in a folder of its own.
"""

import argparse
import importlib
import os
import pkgutil
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.robustness.hostile import Shipped, case, fingerprint, kept  # noqa: E402


def warm():
    """Import every module of the project, so that a forked child starts at once."""
    import assembly
    import energies

    for package in (assembly, energies):
        for module in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
            if not module.name.endswith(".__main__"):  # which would run the command
                importlib.import_module(module.name)


class Child:
    """One run of ``assemble argv`` in ``folder``, forked or spawned."""

    def __init__(self, argv, folder, spawn):
        self.argv, self.folder = [str(a) for a in argv], folder
        self.began = time.perf_counter()
        self.streams = folder / ".stdout", folder / ".stderr"
        self.process = None
        if spawn:
            env = {**os.environ, "PYTHONPATH": str(ROOT)}
            with open(self.streams[0], "w") as out, open(self.streams[1], "w") as err:
                command = [sys.executable, "-m", "assembly.cli", *self.argv]
                self.process = subprocess.Popen(
                    command, cwd=folder, stdout=out, stderr=err, env=env
                )
            return
        sys.stdout.flush()
        sys.stderr.flush()
        self.pid = os.fork()
        if self.pid == 0:
            code = 1
            try:
                code = self._child()
            finally:
                os._exit(code)

    def _child(self):
        try:
            os.chdir(self.folder)
            for fd, path in zip((1, 2), self.streams, strict=True):
                opened = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
                os.dup2(opened, fd)
                os.close(opened)
            signal.signal(signal.SIGINT, signal.default_int_handler)
            sys.argv = ["assemble", *self.argv]
            from assembly.cli.entry import entry

            entry()
            return 0
        except SystemExit as done:
            code = done.code
            if code is None or isinstance(code, int):
                return code or 0
            sys.stderr.write(f"{code}\n")
            return 1
        except BaseException:  # noqa: BLE001 - as the interpreter would end it
            traceback.print_exc()
            return 1
        finally:
            sys.stdout.flush()
            sys.stderr.flush()

    def status(self, limit):
        """The exit status once done (``None`` where it ran past ``limit`` s and was
        killed), or ``False`` while it runs."""
        if self.process is not None:
            code = self.process.poll()
        else:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            code = None if pid == 0 else os.waitstatus_to_exitcode(status)
        if code is not None:
            return code
        if time.perf_counter() - self.began <= limit:
            return False
        self.kill()
        return None

    def kill(self):
        if self.process is not None:
            self.process.kill()
            self.process.wait()
        else:
            os.kill(self.pid, signal.SIGKILL)
            os.waitpid(self.pid, 0)

    def stderr(self):
        return self.streams[1].read_text(errors="replace")


class Runner:
    """Up to ``jobs`` cases at a time, each a list of runs in a folder of its own; the
    outcome of each run counted under its case's label, or the case kept where a run
    broke the property."""

    def __init__(self, scratch, args):
        self.args, self.counts, self.broken = args, Counter(), []
        self.free = [Path(scratch) / f"slot{k}" for k in range(args.jobs)]
        for folder in self.free:
            folder.mkdir()
        self.running = []  # (child, its run, the folder's fingerprint before it, case)

    def slot(self):
        """An empty folder for the next case, once one is free."""
        while not self.free:
            self.poll()
            time.sleep(0.002)
        return emptied(self.free.pop())

    def start(self, folder, case, runs=None):
        runs = case.runs if runs is None else runs
        if not runs:
            self.counts[case.label] += 1
            self.free.append(folder)
            return
        before = fingerprint(folder)
        child = Child(runs[0].argv, folder, self.args.spawn)
        self.running.append((child, runs, before, case))

    def poll(self):
        for entry in list(self.running):
            child, runs, before, case = entry
            status = child.status(self.args.limit)
            if status is False:
                continue
            self.running.remove(entry)
            if self._counted(child, status, runs[0], before, case) and runs[1:]:
                self.start(child.folder, case, runs[1:])
            else:
                self.free.append(child.folder)
            done = sum(self.counts.values())
            if done % 250 == 0:
                print(f"{done} runs: {len(self.broken)} broken", file=sys.stderr, flush=True)

    def finish(self):
        while self.running:
            self.poll()
            time.sleep(0.002)

    def stop(self):
        """Kill the runs still going (the fuzz ended early)."""
        for child, _, _, _ in self.running:
            child.kill()
        self.running.clear()

    def _counted(self, child, status, run, before, case):
        err = child.stderr()
        try:
            if status is None:
                raise AssertionError(f"ran past {self.args.limit:.0f} s")
            kind = kept(run, status, err, before, fingerprint(child.folder))
            self.counts[f"{case.label}: {kind}"] += 1
            return True
        except AssertionError as error:
            self.counts[f"{case.label}: BROKEN"] += 1
            kept_at = self.args.keep / f"{len(self.broken):05d}"
            shutil.copytree(child.folder, kept_at, dirs_exist_ok=True)
            (kept_at / "argv.txt").write_text(" ".join(run.argv) + "\n")
            reason = (str(error).splitlines() or [""])[0][:200]
            self.broken.append((kept_at, f"{case.label}: {run.argv[0]}", reason))
            return False


def emptied(folder):
    for path in folder.iterdir():
        shutil.rmtree(path) if path.is_dir() else path.unlink()
    return folder


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--inputs", type=int, default=2000, help="cases (2000)")
    parser.add_argument("--command", help="fuzz only this command")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--limit", type=float, default=60.0, help="seconds per run (60)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--spawn", action="store_true", help="a fresh interpreter per run")
    parser.add_argument("--keep", type=Path, default=Path("fuzz-failures"))
    args = parser.parse_args()
    if not args.spawn:
        warm()
    began = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    with tempfile.TemporaryDirectory() as scratch:
        shipped = Shipped(Path(scratch) / "shipped")
        runner = Runner(scratch, args)
        try:
            for _ in range(args.inputs):
                folder = runner.slot()
                runner.start(folder, case(rng, shipped, folder, args.command))
            runner.finish()
        finally:
            runner.stop()
    for label, count in sorted(runner.counts.items()):
        print(f"{count:6d}  {label}")
    for kept_at, command, reason in runner.broken:
        print(f"broken {kept_at} {command}: {reason}")
    seconds = time.perf_counter() - began
    print(f"{sum(runner.counts.values())} runs of {args.inputs} inputs in {seconds:.0f} s")
    return 1 if runner.broken else 0


if __name__ == "__main__":
    sys.exit(main())
