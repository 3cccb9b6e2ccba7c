"""Hostile inputs for every command of ``assemble``, and the property each run keeps.

A case is a label and a list of runs in one folder; each run is the arguments of one
command and the folder its outputs go to. ``Shipped`` makes, once, the valid files and
output folders the cases damage; ``case(rng, shipped, folder)`` writes one case's
inputs into ``folder`` and returns it. ``kept(run, status, err, before, after)`` is the
property: exit 2 with one ``error:`` line and nothing written, or exit 0 or 1 with
outputs that parse and rigid poses; never a traceback, and the inputs left as they were.
Used by ``test_fuzz.py`` (a few seeds per command) and ``scripts/fuzz.py`` (thousands,
each in a process of its own with a time limit)."""

import copy
import hashlib
import json
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import laspy
import numpy as np
import rtoml
import trimesh

from tests.helpers import CHAIN, MESHES, ROOT
from tests.robustness.fuzzing import mutate, outcome, run_in_process, written

HOSTILE_WORDS = ["abc", "nan", "inf", "-inf", "-1", "0", "1e308", "-1e308", "1e-320", "", " "]
HOSTILE_WORDS += ["99999999999999999999", "1,5", "0x10", "--", "-o", "../", "x" * 300]
MESH_FORMATS = (".stl", ".obj", ".ply", ".off", ".glb")
CLOUD_FORMATS = (".npy", ".xyz", ".pts", ".las", ".laz")
DOCUMENT_BLOCK = re.compile(r"^\$ cat > (\S+) <<'EOF'\n(.*?)^EOF$", re.S | re.M)


@dataclass
class Run:
    """One command: its arguments, the folder its outputs go to (or None where it
    writes into its input, as ``view`` does), and whether it is a ``check``."""

    argv: list[str]
    out: Path | None
    check: bool = False


@dataclass
class Case:
    label: str
    runs: list[Run] = field(default_factory=list)


def documented(name):
    """The TOML document that the docs' ``cat > name`` block writes, its mesh paths made
    absolute (the docs run in the repository's top folder)."""
    for page in (ROOT / "docs").glob("*.md"):
        for found, text in DOCUMENT_BLOCK.findall(page.read_text()):
            if found == name:
                return absolute(rtoml.loads(text), ROOT)
    raise LookupError(f"no docs block writes {name}")


def absolute(document, base):
    """``document`` with every string naming a file below ``base`` made absolute."""
    if isinstance(document, dict):
        return {key: absolute(value, base) for key, value in document.items()}
    if isinstance(document, list):
        return [absolute(value, base) for value in document]
    if isinstance(document, str) and document and (Path(base) / document).is_file():
        return str(Path(base) / document)
    return document


def run_documents():
    """``{name: document}`` of assembly specs: the chain of the CLI tests, the docs' spec
    of every constraint type, its route of parameterized pipes, the closure demo."""
    chain = CHAIN.format(
        pipe=MESHES / "pipe_straight_250.stl",
        elbow=MESHES / "elbow_90.stl",
        short=MESHES / "pipe_straight_100.stl",
    )
    return {
        "chain": rtoml.loads(chain),
        "every constraint": documented("every.toml"),
        "spools": documented("spools.toml"),
        "closure": absolute(rtoml.load(MESHES / "closure.toml"), MESHES),
    }


def spacetime_documents():
    """``{name: document}`` of particle specs: the README's flight round a sphere, and
    one that holds every constraint type, ``avoid_mesh`` among them."""
    flight = rtoml.load(MESHES / "flight_obstacles.toml")
    every = copy.deepcopy(flight)
    every["name"] = "every constraint"
    every["constraints"].append({"type": "avoid_mesh", "mesh": "cap_small.stl", "margin": 0.05})
    return {"flight": flight, "every constraint": every}


class Shipped:
    """Valid files of every format read, and an output folder of each command, made
    once in ``folder``: the material the cases damage."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.files = self._files()
        self.outputs = self._outputs()

    def _files(self):
        cap = trimesh.load(MESHES / "cap.stl")
        files = {}
        for suffix in MESH_FORMATS:
            files[suffix] = self.folder / f"cap{suffix}"
            cap.export(files[suffix])
        small = cap.copy()
        small.apply_scale(0.001)
        small.apply_translation([0.5, 0.4, 0.1])
        small.export(self.folder / "cap_small.stl")
        points, _ = trimesh.sample.sample_surface(cap, 600, seed=0)
        files[".npy"] = self.folder / "scan.npy"
        np.save(files[".npy"], points)
        for suffix in (".xyz", ".pts"):
            files[suffix] = self.folder / f"scan{suffix}"
            np.savetxt(files[suffix], points)
        header = laspy.LasHeader(point_format=3, version="1.2")
        header.scales, header.offsets = [1e-4] * 3, points.min(axis=0)
        las = laspy.LasData(header)
        las.x, las.y, las.z = points.T
        files[".las"] = self.folder / "scan.las"
        las.write(files[".las"])
        files[".laz"] = self.folder / "scan.laz"
        shutil.copy(files[".las"], files[".laz"])
        files["cloud.ply"] = self.folder / "cloud.ply"
        trimesh.PointCloud(points).export(files["cloud.ply"])
        library = self.folder / "library"
        library.mkdir(exist_ok=True)
        for stem in ("cap", "elbow_45", "pipe_straight_100"):
            shutil.copy(MESHES / f"{stem}.stl", library / f"{stem}.stl")
        files["library"] = library
        return files

    def _outputs(self):
        spec = self.folder / "chain.toml"
        spec.write_text(rtoml.dumps(run_documents()["chain"]))
        flight = self.folder / "flight.toml"
        flight.write_text((MESHES / "flight_obstacles.toml").read_text())
        commands = {
            "run": ["run", spec],
            "fit": ["fit", self.files[".npy"], MESHES / "cap.stl"],
            "spacetime": ["spacetime", flight, "--max-iterations", "3"],
            "motion": ["motion", spec, "--no-render"],
            "identify": ["identify", self.files[".npy"], self.files["library"]],
        }
        outputs = {}
        for command, argv in commands.items():
            outputs[command] = self.folder / f"{command}_out"
            if not outputs[command].is_dir():
                status, err = run_in_process([*argv, "-o", outputs[command]])
                assert status in (0, 1), f"{command}: {err}"
        return outputs


def pick(rng, values):
    return values[int(rng.integers(len(values)))]


def garbage(rng, data):
    """The bytes of a valid file made hostile: emptied, random, its head kept before
    random bytes, cut short, or some bytes replaced."""
    kind = pick(rng, ["empty", "random", "head", "cut", "flipped"])
    if kind == "empty" or not data:
        return b"", kind
    if kind == "random":
        return rng.bytes(int(rng.integers(1, 4096))), kind
    if kind == "head":
        keep = int(rng.integers(1, min(len(data), 400) + 1))
        return data[:keep] + rng.bytes(int(rng.integers(0, 2000))), kind
    if kind == "cut":
        return data[: int(rng.integers(len(data)))], kind
    damaged = bytearray(data)
    for at in rng.integers(len(data), size=int(rng.integers(1, 21))):
        damaged[at] = int(rng.integers(256))
    return bytes(damaged), kind


def hostile_file(rng, shipped, folder, formats):
    """A file of one of ``formats`` (suffixes) made hostile in ``folder``; its label."""
    suffix = pick(rng, list(formats))
    source = shipped.files[suffix]
    data, kind = garbage(rng, source.read_bytes())
    path = Path(folder) / f"input{Path(source).suffix}"
    path.write_bytes(data)
    return path, f"{suffix.lstrip('.')} {kind}"


def hostile_mesh(rng, folder):
    """A shipped mesh made hostile, written as OBJ: a NaN, huge or collapsed vertex,
    all faces flat, scaled to 1e-9..1e9 or moved up to 1e16 of its size."""
    mesh = trimesh.load(MESHES / pick(rng, ["cap.stl", "elbow_45.stl", "tee_equal.stl"]))
    vertices = np.array(mesh.vertices)
    kind = pick(rng, ["nan", "huge", "collapsed", "flat", "scale", "offset", "scaled offset"])
    if kind == "nan":
        vertices[rng.integers(len(vertices))] = np.nan
    elif kind == "huge":
        vertices[rng.integers(len(vertices))] = 1e300
    elif kind == "collapsed":
        vertices[:] = vertices[0]
    elif kind == "flat":
        vertices[:, 1:] = 0.0
    if kind in ("scale", "scaled offset"):
        vertices *= pick(rng, [1e-9, 1e-6, 1e3, 1e9])
    if kind in ("offset", "scaled offset"):
        vertices += pick(rng, [1e3, 1e6, 1e9, 1e16]) * np.ptp(vertices, axis=0).max()
    path = Path(folder) / "part.obj"
    trimesh.Trimesh(vertices, mesh.faces, process=False).export(path)
    return path, kind


def hostile_option(rng, options):
    """``[option, hostile word]`` of one of ``options`` (a quarter of the time), or ``[]``."""
    if rng.random() < 0.75:
        return []
    return [pick(rng, options), pick(rng, HOSTILE_WORDS)]


def picker(rng):
    return (lambda values: pick(rng, values)), (lambda low, high: int(rng.integers(low, high + 1)))


def damaged_folder(rng, shipped, folder):
    """A copy of one command's output folder with one file damaged, deleted, swapped
    for a folder, or its JSON mutated; the command, the copy and a label."""
    command = pick(rng, sorted(shipped.outputs))
    copied = Path(folder) / f"{command}_out"
    shutil.copytree(shipped.outputs[command], copied)
    target = pick(rng, sorted(p for p in copied.iterdir() if p.is_file()))
    kind = pick(rng, ["bytes", "deleted", "folder", "json"])
    if kind == "deleted":
        target.unlink()
    elif kind == "folder":
        target.unlink()
        target.mkdir()
    elif kind == "json" and target.suffix == ".json":
        document = json.loads(target.read_text())
        target.write_text(json.dumps(mutate(document, *picker(rng))))
    else:
        kind = "bytes"
        target.write_bytes(garbage(rng, target.read_bytes())[0])
    return command, copied, f"{command} folder, {target.name} {kind}"


def _spec_case(rng, shipped, folder, command):
    documents = spacetime_documents() if command == "spacetime" else run_documents()
    name = "chain" if command == "motion" else pick(rng, sorted(documents))
    spec = written(mutate(documents[name], *picker(rng)), folder)
    if spec is None:
        return Case("not writable as TOML")
    if command == "spacetime":
        shutil.copy(shipped.folder / "cap_small.stl", folder / "cap_small.stl")
    out = folder / "out"
    extra = hostile_option(rng, OPTIONS[command]) + (["--no-render"] if command == "motion" else [])
    runs = [Run(["check", str(spec)], None, check=True)] if command == "run" else []
    runs.append(Run([command, str(spec), *extra, "-o", str(out)], out))
    return Case(f"{command} spec ({name})", runs)


def _motion_case(rng, shipped, folder):
    if rng.random() < 0.5:
        return _spec_case(rng, shipped, folder, "motion")
    _, source, label = damaged_folder(rng, shipped, folder)
    out = folder / "out"
    return Case(
        f"motion of a {label}", [Run(["motion", str(source), "--no-render", "-o", str(out)], out)]
    )


def _fit_case(rng, shipped, folder):
    if rng.random() < 0.5:
        part, kind = hostile_mesh(rng, folder)
    else:
        part, kind = hostile_file(rng, shipped, folder, (*MESH_FORMATS, *CLOUD_FORMATS))
    target = MESHES / "cap.stl"
    if rng.random() < 0.3:
        part, target = shipped.files[".stl"], part
    out = folder / "out"
    argv = ["fit", str(part), str(target), *hostile_option(rng, OPTIONS["fit"]), "-o", str(out)]
    return Case(f"fit ({kind})", [Run(argv, out)])


def _identify_case(rng, shipped, folder):
    scan, kind = hostile_file(rng, shipped, folder, (*MESH_FORMATS, *CLOUD_FORMATS))
    library = shipped.files["library"]
    if rng.random() < 0.4:
        library = folder / "library"
        shutil.copytree(shipped.files["library"], library)
        hostile_file(rng, shipped, library, MESH_FORMATS)
        scan, kind = shipped.files[".npy"], "a library with a damaged mesh"
    out = folder / "out"
    argv = ["identify", str(scan), str(library), *hostile_option(rng, OPTIONS["identify"])]
    return Case(f"identify ({kind})", [Run([*argv, "-o", str(out)], out)])


def _view_case(rng, shipped, folder):
    _, copied, label = damaged_folder(rng, shipped, folder)
    argv = ["view", str(copied), *hostile_option(rng, OPTIONS["view"])]
    return Case(f"view of a {label.split(',')[0]}", [Run(argv, None)])


def _batch_case(rng, shipped, folder):
    chain = written(run_documents()["chain"], folder, "chain.toml")
    manifest = {
        "jobs": [
            {"name": "a", "command": "check", "args": [chain.name]},
            {"name": "b", "command": "run", "args": [chain.name, "--max-seconds", "20"]},
        ]
    }
    out = folder / "out"
    label = "batch manifest"
    if rng.random() < 0.3:
        out.mkdir()
        record = '{"job": "a", "command": "check", "exit": 0, "status": "valid", "error": null}\n'
        (out / "results.jsonl").write_bytes(garbage(rng, record.encode())[0])
        label = "batch over damaged results"
    else:
        manifest = mutate(manifest, *picker(rng))
    path = written(manifest, folder, "jobs.toml")
    if path is None:
        return Case("not writable as TOML")
    return Case(label, [Run(["batch", str(path), "--workers", "1", "-o", str(out)], out)])


def _demo_case(rng, shipped, folder):
    out = folder / "out"
    argv = ["demo", "--no-render", *hostile_option(rng, OPTIONS["demo"]), "-o", str(out)]
    return Case("demo", [Run(argv, out)])


OPTIONS = {
    "run": ["--method", "--snap", "--max-seconds", "--view"],
    "spacetime": ["--max-iterations", "--max-seconds"],
    "motion": ["--explode", "--floor", "--max-seconds"],
    "fit": ["--samples", "--loss", "--trim", "--inlier-distance", "--min-inliers", "--method"],
    "identify": ["-k", "--samples"],
    "view": ["--view"],
    "demo": ["--view", "-o"],
}
MAKERS = {  # command: (share of the cases, maker)
    "run": (0.25, lambda rng, shipped, folder: _spec_case(rng, shipped, folder, "run")),
    "spacetime": (0.12, lambda rng, shipped, folder: _spec_case(rng, shipped, folder, "spacetime")),
    "fit": (0.14, _fit_case),
    "identify": (0.12, _identify_case),
    "motion": (0.10, _motion_case),
    "view": (0.17, _view_case),
    "batch": (0.07, _batch_case),
    "demo": (0.03, _demo_case),
}


def case(rng, shipped, folder, command=None):
    """One hostile case of ``command`` (else of a command drawn by its share), its inputs
    written in ``folder``."""
    if command is None:
        shares = np.array([share for share, _ in MAKERS.values()])
        command = list(MAKERS)[int(rng.choice(len(MAKERS), p=shares / shares.sum()))]
    return MAKERS[command][1](rng, shipped, Path(folder))


def fingerprint(folder):
    """``{path: digest}`` of the files below ``folder`` (but its pictures from ``view``)."""
    return {
        path: hashlib.sha1(path.read_bytes()).hexdigest()
        for path in sorted(Path(folder).rglob("*"))
        if path.is_file() and path.name != "view.png" and not path.name.startswith(".")
    }


def kept(run, status, err, before, after):
    """The outcome of ``run`` (exit ``status``, its ``err``), or an ``AssertionError``
    naming what broke the property; ``before``/``after`` are the ``fingerprint`` of its
    folder around it: inputs are never modified, and a refusal writes nothing."""
    assert "Traceback" not in err, err
    assert status in (0, 1, 2), f"exit status {status}: {err}"
    inside = run.out if run.out is not None else Path("/nonexistent")
    changed = {p for p in before.keys() | after.keys() if before.get(p) != after.get(p)}
    modified = sorted(p.name for p in changed if inside not in p.parents)
    assert not modified, f"an input was modified: {modified}"
    if status == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), err
        assert not changed, "a refused input wrote files"
        return "refused"
    if run.check:
        return "checked"
    if run.out is None:
        return "shown"
    return outcome(status, err, run.out)
