"""Running ``assemble`` as a user would, on spec files written into a temporary folder."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MESHES = ROOT / "meshes"


def assemble(*args, cwd=None):
    """``(exit status, stdout, stderr)`` of ``python -m assembly.cli ...``."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-m", "assembly.cli", *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    return done.returncode, done.stdout, done.stderr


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
