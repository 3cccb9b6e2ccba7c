"""Fuzz ``assemble`` with mutated specs and fit inputs, each run in a process of its own.

    python scripts/fuzz.py [--specs 10000] [--fits 1000] [--seed 0] [--limit 30] [--jobs 2]

Specs are mutations of the three-piece chain (``run``, after ``check``) and of the
README's flight around a sphere (``spacetime``), half each (``tests/robustness/fuzzing.py``:
hostile values, dropped keys, entries repeated up to 500 times, added keys). Fit inputs
are shipped meshes made hostile: a NaN, huge or collapsed vertex, all faces flat, the
scale or offset taken to 1e-9 or 1e9, or hostile ``--samples``. Each run must keep the
property of ``fuzzing.outcome`` within ``--limit`` seconds. Printed: the counts by
outcome, and each run that broke the property with its reason, input kept under
``--keep``.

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
import trimesh
from hypothesis import HealthCheck, Phase, given, seed, settings

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.robustness.fuzzing import mutated, outcome, sources, written  # noqa: E402

MESHES = ROOT / "meshes"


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
    """Up to ``jobs`` inputs at a time, each a list of runs in a folder of its own; the
    outcome of each run counted under its input's label, or the input kept where a run
    broke the property."""

    def __init__(self, scratch, args):
        self.args, self.counts, self.broken = args, Counter(), []
        self.free = [Path(scratch) / f"slot{k}" for k in range(args.jobs)]
        for folder in self.free:
            folder.mkdir()
        self.running = []  # (child, label, remaining runs)

    def slot(self):
        """An empty folder for the next input, once one is free."""
        while not self.free:
            self.poll()
            time.sleep(0.002)
        return emptied(self.free.pop())

    def start(self, folder, label, runs):
        self.running.append((Child(runs[0], folder, self.args.spawn), label, runs[1:]))

    def poll(self):
        for entry in list(self.running):
            child, label, rest = entry
            status = child.status(self.args.limit)
            if status is False:
                continue
            self.running.remove(entry)
            if self._counted(child, status, label) and rest:
                self.running.append(
                    (Child(rest[0], child.folder, self.args.spawn), label, rest[1:])
                )
            else:
                self.free.append(child.folder)
            done = sum(self.counts.values())
            if done % 500 == 0:
                print(f"{done} runs: {dict(self.counts)}", file=sys.stderr, flush=True)

    def finish(self):
        while self.running:
            self.poll()
            time.sleep(0.002)

    def stop(self):
        """Kill the runs still going (the fuzz ended early)."""
        for child, _, _ in self.running:
            child.kill()
        self.running.clear()

    def _counted(self, child, status, label):
        err = child.stderr()
        try:
            if status is None:
                raise AssertionError(f"ran past {self.args.limit:.0f} s")
            if child.argv[0] == "check":
                assert status in (0, 1, 2) and "Traceback" not in err, err
                kind = "checked"
            else:
                kind = outcome(status, err, child.folder / "out")
            self.counts[f"{label}: {kind}"] += 1
            return True
        except AssertionError as error:
            self.counts[f"{label}: BROKEN"] += 1
            kept = self.args.keep / f"{len(self.broken):05d}"
            kept.mkdir(parents=True, exist_ok=True)
            for path in child.folder.iterdir():
                if path.is_file():
                    shutil.copy(path, kept / path.name)
            reason = (str(error).splitlines() or [""])[0][:200]
            self.broken.append((kept, " ".join(child.argv[:1]), reason))
            return False


def emptied(folder):
    for path in folder.iterdir():
        shutil.rmtree(path) if path.is_dir() else path.unlink()
    return folder


def hostile_mesh(rng, folder):
    """A shipped mesh made hostile, written as OBJ; the command's extra arguments."""
    mesh = trimesh.load(MESHES / rng.choice(["cap.stl", "elbow_45.stl", "tee_equal.stl"]))
    vertices = np.array(mesh.vertices)
    kind = rng.choice(["nan", "huge", "collapsed", "flat", "scale", "offset", "samples"])
    extra = []
    if kind == "nan":
        vertices[rng.integers(len(vertices))] = np.nan
    elif kind == "huge":
        vertices[rng.integers(len(vertices))] = 1e300
    elif kind == "collapsed":
        vertices[:] = vertices[0]
    elif kind == "flat":
        vertices[:, 2] = 0.0
        vertices[:, 1] = 0.0
    elif kind == "scale":
        vertices *= rng.choice([1e-9, 1e-6, 1e3, 1e9])
    elif kind == "offset":
        vertices += rng.choice([1e6, 1e9, 1e16]) * mesh.scale
    else:
        extra = ["--samples", str(rng.choice([0, -5, 3, 99999999999, 1_000_001]))]
    path = folder / "part.obj"
    trimesh.Trimesh(vertices, mesh.faces, process=False).export(path)
    return path, kind, extra


def fuzz_specs(command, document, runner, args):
    """``args.specs // 2`` mutations of ``document`` through ``command`` (and ``check``)."""

    @seed(args.seed)
    @settings(
        max_examples=args.specs // 2,
        database=None,
        deadline=None,
        phases=[Phase.generate],
        suppress_health_check=list(HealthCheck),
    )
    @given(mutant=mutated(document))
    def one(mutant):
        folder = runner.slot()
        spec = written(mutant, folder)
        if spec is None:
            runner.counts["not writable as TOML"] += 1
            runner.free.append(folder)
            return
        runs = [["check", spec]] if command == "run" else []
        runs.append([command, spec, "-o", folder / "out"])
        runner.start(folder, f"{command} spec", runs)

    one()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--specs", type=int, default=10_000)
    parser.add_argument("--fits", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--limit", type=float, default=30.0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--spawn", action="store_true", help="a fresh interpreter per run")
    parser.add_argument("--keep", type=Path, default=Path("fuzz-failures"))
    args = parser.parse_args()
    if not args.spawn:
        warm()
    began = time.perf_counter()
    documents = sources()
    with tempfile.TemporaryDirectory() as scratch:
        runner = Runner(scratch, args)
        try:
            for command in ("run", "spacetime"):
                fuzz_specs(command, documents[command], runner, args)
            rng = np.random.default_rng(args.seed)
            for _ in range(args.fits):
                folder = runner.slot()
                part, kind, extra = hostile_mesh(rng, folder)
                runs = [["fit", part, MESHES / "cap.stl", "-o", folder / "out", *extra]]
                runner.start(folder, f"fit ({kind})", runs)
            runner.finish()
        finally:
            runner.stop()
    for label, count in sorted(runner.counts.items()):
        print(f"{count:6d}  {label}")
    for kept, command, reason in runner.broken:
        print(f"broken {kept} {command}: {reason}")
    print(f"{sum(runner.counts.values())} runs in {time.perf_counter() - began:.0f} s")
    return 1 if runner.broken else 0


if __name__ == "__main__":
    sys.exit(main())
