"""Output files: each written whole, under a temporary name first, then renamed."""

import json
import os
import tempfile
from pathlib import Path

import numpy as np
import trimesh


def write_atomic(path, data):
    """Write bytes or text to ``path`` so that it never exists half-written."""
    path = Path(path)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(payload)
        os.chmod(temporary, 0o644)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def poses_json(poses):
    """``{"part": 4x4 list}`` text of ``world_from_part`` matrices."""
    return json.dumps({name: np.asarray(m).tolist() for name, m in poses.items()}, indent=2) + "\n"


def scene(parts, poses):
    """A trimesh scene with one node per part, named after it, at its pose."""
    out = trimesh.Scene()
    for part in parts:
        out.add_geometry(
            part.mesh,
            node_name=part.name,
            geom_name=part.name,
            transform=np.asarray(poses[part.name]),
        )
    return out


def glb_bytes(parts, poses):
    return trimesh.exchange.gltf.export_glb(scene(parts, poses))


def write_outputs(folder, poses, report, parts):
    """``poses.json``, ``report.json`` and ``assembly.glb`` in ``folder`` (made if needed)."""
    files = {
        "poses.json": poses_json(poses),
        "report.json": json.dumps(report, indent=2) + "\n",
        "assembly.glb": glb_bytes(parts, poses),
    }
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for name, payload in files.items():
        write_atomic(folder / name, payload)
