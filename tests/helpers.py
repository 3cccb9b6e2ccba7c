"""Running ``assemble`` as a user would, on spec files written into a temporary folder."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MESHES = ROOT / "meshes"
REAL = MESHES / "real"  # the real meshes of meshes/real/SOURCES.md


FACING_NOZZLES = """
[parts.tank_nozzle]
kind = "pipe"
size = "2"
length = 100.0
fixed = true

[parts.pump_nozzle]
kind = "pipe"
size = "2"
length = 100.0
fixed = true
position = [0.0, 0.0, 1000.4]
rotation = [180.0, 0.0, 0.0]
"""  # two fixed NPS 2 stubs whose outlets face each other 800.4 mm apart, for routes


def assemble(*args, cwd=None, timeout=300):
    """``(exit status, stdout, stderr)`` of ``python -m assembly.cli ...``; raises
    ``subprocess.TimeoutExpired`` past ``timeout`` seconds."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-m", "assembly.cli", *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        env=env,
        timeout=timeout,
    )
    return done.returncode, done.stdout, done.stderr


def validator():
    """``(folder, node)`` of the installed Khronos glTF validator, or None."""
    folder = os.environ.get("GLTF_VALIDATOR_DIR", str(ROOT / ".ci" / "node"))
    module = Path(folder) / "node_modules" / "gltf-validator"
    return (
        (Path(folder), shutil.which("node")) if module.is_dir() and shutil.which("node") else None
    )


VALIDATE = (
    "const v = require('gltf-validator'); const fs = require('fs');"
    "v.validateBytes(new Uint8Array(fs.readFileSync(process.argv[1])))"
    ".then(r => { console.log(JSON.stringify({issues: r.issues, info: r.info}));"
    " process.exit(r.issues.numErrors ? 1 : 0); })"
    ".catch(e => { console.error(e); process.exit(2); });"
)


def validate_glb(path):
    """``(completed process, its report {"issues", "info"} or None)`` of the Khronos
    validator on a GLB file; the validator must be installed (``validator()``)."""
    folder, node = validator()
    done = subprocess.run(
        [node, "-e", VALIDATE, str(path)], cwd=folder, capture_output=True, text=True, timeout=120
    )
    return done, (json.loads(done.stdout) if done.stdout.strip() else None)


def mesh_path(folder, stem):
    """The shipped mesh as a path relative to ``folder``, as a spec would give it."""
    return os.path.relpath(MESHES / f"{stem}.stl", folder)


CHAIN = """
name = "three pieces"
[solver]
tolerance = 1e-14

[parts.base]
mesh = "{pipe}"
fixed = true

[parts.bend]
mesh = "{elbow}"
position = [3.0, -2.0, 255.0]
rotation = [4.0, 3.0, -5.0]

[parts.spool]
mesh = "{short}"
position = [80.0, 5.0, 322.0]
rotation = [0.0, 93.0, 2.0]

[[constraints]]
type = "mate"
a = "base.outlet"
b = "bend.inlet"
twist = 0.0

[[constraints]]
type = "mate"
a = "bend.outlet"
b = "spool.inlet"
"""


def chain_spec(folder, text=CHAIN, name="spec.toml"):
    path = Path(folder) / name
    path.write_text(
        text.format(
            pipe=mesh_path(folder, "pipe_straight_250"),
            elbow=mesh_path(folder, "elbow_90"),
            short=mesh_path(folder, "pipe_straight_100"),
        )
    )
    return path
