"""Output files: each written whole, under a temporary name first, then renamed.

``assembly.glb`` is glTF 2.0 binary (Khronos): each distinct mesh is stored once and
every part is a node, named after it, that points at its mesh with its
``world_from_part`` as the node matrix, so that a thousand parts cut from one file
cost one mesh. The container is written here directly, as arrays; trimesh's scene
graph costs tens of microseconds a node, too much for 100,000 parts.
"""

import json
import math
import os
import struct
import tempfile
from pathlib import Path

import numpy as np

GLB_MAGIC, JSON_CHUNK, BIN_CHUNK = 0x46546C67, 0x4E4F534A, 0x004E4942
FLOAT, UNSIGNED_INT = 5126, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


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


def poses_json(names, world_from_part):
    """``{"part": 4x4 list}`` text of ``world_from_part (P, 4, 4)``, a part per line."""
    if not names:
        return "{}\n"
    matrices = json.dumps(np.asarray(world_from_part, dtype=float).tolist(), allow_nan=False)
    rows = matrices[3:-3].split("]], [[")  # one C call; numbers hold no brackets
    body = ",\n".join(map("  {}: [[{}]]".format, map(json.dumps, names), rows))
    return "{\n" + body + "\n}\n"


def report_json(report):
    """The report as standard JSON text, a top-level key per line. A number that is not
    finite is written as ``null``, and its place listed under ``non_finite``."""
    places = []
    report = {key: _finite(value, key, places) for key, value in report.items()}
    if places:
        report["non_finite"] = places
    body = ",\n".join(
        f"  {json.dumps(key)}: {json.dumps(value, allow_nan=False)}"
        for key, value in report.items()
    )
    return "{\n" + body + "\n}\n"


def _finite(value, where, places):
    """``value`` with each non-finite number replaced by ``None`` (its place appended to
    ``places``); numpy scalars and arrays become Python numbers and lists."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        if math.isfinite(value):
            return value
        places.append(where)
        return None
    if isinstance(value, dict):
        return {k: _finite(v, f"{where}.{k}", places) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v, f"{where}[{i}]", places) for i, v in enumerate(value)]
    return value


def _padded(data, fill):
    return data + fill * (-len(data) % 4)


def _track_accessors(tracks, views, accessors, chunks, offset):
    """Append the keyframes of animation ``tracks`` to the buffer: per track its times,
    translations and rotations; returns the glTF ``animations`` list and the offset."""
    channels, samplers = [], []
    for node, (times, translations, rotations) in tracks.items():
        arrays = (
            (np.asarray(times, dtype=np.float32), "SCALAR"),
            (np.asarray(translations, dtype=np.float32), "VEC3"),
            (np.asarray(rotations, dtype=np.float32), "VEC4"),
        )
        first = len(accessors)
        for data, kind in arrays:
            raw = _padded(data.tobytes(), b"\x00")
            views.append({"buffer": 0, "byteOffset": offset, "byteLength": data.nbytes})
            chunks.append(raw)
            offset += len(raw)
            accessor = {
                "bufferView": len(views) - 1,
                "componentType": FLOAT,
                "count": len(data),
                "type": kind,
            }
            if kind == "SCALAR":
                accessor.update(min=[float(data.min())], max=[float(data.max())])
            accessors.append(accessor)
        for path, output in (("translation", first + 1), ("rotation", first + 2)):
            channels.append({"sampler": len(samplers), "target": {"node": node, "path": path}})
            samplers.append({"input": first, "output": output, "interpolation": "LINEAR"})
    return [{"name": "motion", "channels": channels, "samplers": samplers}], offset


def glb_bytes(parts, world_from_part, tracks=None):
    """A GLB scene of parts ``(P,)`` at poses ``(P, 4, 4)``, one mesh per distinct mesh object.

    ``tracks``: ``{part index: (times (k,), translations (k, 3), rotations (k, 4))}``, an
    animation of those parts (rotations as quaternions, scalar last): their nodes take
    the first keyframe as translation and rotation instead of a matrix, as glTF asks of
    animated nodes, and one animation holds a translation and a rotation channel each.
    """
    meshes, mesh_of = {}, []
    for part in parts:
        mesh_of.append(meshes.setdefault(id(part.mesh), (len(meshes), part.mesh))[0])
    accessors, views, gltf_meshes, chunks, offset = [], [], [], [], 0
    for index, mesh in meshes.values():
        vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float32)
        faces = np.ascontiguousarray(mesh.faces, dtype=np.uint32)
        for data, target in ((vertices, ARRAY_BUFFER), (faces, ELEMENT_ARRAY_BUFFER)):
            raw = _padded(data.tobytes(), b"\x00")
            views.append(
                {"buffer": 0, "byteOffset": offset, "byteLength": data.nbytes, "target": target}
            )
            chunks.append(raw)
            offset += len(raw)
        accessors.append(
            {
                "bufferView": len(views) - 2,
                "componentType": FLOAT,
                "count": len(vertices),
                "type": "VEC3",
                "min": vertices.min(axis=0).tolist(),
                "max": vertices.max(axis=0).tolist(),
            }
        )
        accessors.append(
            {
                "bufferView": len(views) - 1,
                "componentType": UNSIGNED_INT,
                "count": faces.size,
                "type": "SCALAR",
            }
        )
        name = str(mesh.metadata.get("file_name") or f"mesh{index}")
        gltf_meshes.append(
            {
                "name": name,
                "primitives": [
                    {"attributes": {"POSITION": 2 * index}, "indices": 2 * index + 1, "mode": 4}
                ],
            }
        )
    matrices = np.swapaxes(np.asarray(world_from_part, dtype=float), 1, 2).reshape(-1, 16)
    nodes = [
        {"name": part.name, "mesh": mesh, "matrix": matrix}
        for part, mesh, matrix in zip(parts, mesh_of, matrices.tolist(), strict=True)
    ]
    animations = []
    if tracks:
        for node, (_, translations, rotations) in tracks.items():
            del nodes[node]["matrix"]
            nodes[node]["translation"] = [float(v) for v in translations[0]]
            nodes[node]["rotation"] = [float(v) for v in rotations[0]]
        animations, offset = _track_accessors(tracks, views, accessors, chunks, offset)
    document = {
        "asset": {"version": "2.0", "generator": "assembly-solver"},
        "scene": 0,
        "scenes": [{"nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "meshes": gltf_meshes,
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": offset}],
    }
    if animations:
        document["animations"] = animations
    text = _padded(json.dumps(document, separators=(",", ":")).encode("utf-8"), b" ")
    binary = b"".join(chunks)
    length = 12 + 8 + len(text) + 8 + len(binary)
    return b"".join(
        [
            struct.pack("<III", GLB_MAGIC, 2, length),
            struct.pack("<II", len(text), JSON_CHUNK),
            text,
            struct.pack("<II", len(binary), BIN_CHUNK),
            binary,
        ]
    )


# every file that a command of this tool writes into an output folder
WRITTEN = (
    "poses.json",
    "report.json",
    "assembly.glb",
    "assembly.png",
    "assembly.gif",
    "view.png",
    "fit.png",
    "fit.gif",
    "trajectory.csv",
    "trajectory.png",
    "trajectory.gif",
    "forces.png",
    "cutlist.csv",
    "bom.csv",
    "pipeline.pcf",
    "motion.glb",
    "motion.gif",
    "motion.csv",
)


_HELD = {}  # folder -> its open lock file, for this process's command (``release_folders``)


class FolderBusy(Exception):
    """Another process holds the lock of an output folder."""


def lock_folder(folder):
    """Hold ``folder``'s lock (``flock`` on the folder itself: no file is left in it)
    until ``release_folders``; ``FolderBusy`` where another run holds it."""
    import fcntl

    folder = Path(folder).resolve()
    if folder in _HELD:
        return
    handle = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(handle)
        raise FolderBusy(folder) from None
    _HELD[folder] = handle


def release_folders():
    """Let go of every output folder this process holds."""
    while _HELD:
        os.close(_HELD.popitem()[1])


def fresh_folder(folder):
    """Make ``folder`` ready for one run: made where missing, locked for this command
    (``lock_folder``), and cleared of the files that earlier runs of this tool wrote
    there (``WRITTEN``; nothing else is touched).

    Raises ``NotADirectoryError`` where ``folder`` or a parent of it is a file.
    """
    folder = Path(folder)
    for above in (folder, *folder.parents):
        if above.exists() and not above.is_dir():
            raise NotADirectoryError(f"{above} is a file, not a folder")
    folder.mkdir(parents=True, exist_ok=True)
    lock_folder(folder)
    for name in WRITTEN:
        (folder / name).unlink(missing_ok=True)
    return folder


def write_outputs(folder, names, world_from_part, report, parts):
    """``poses.json``, ``report.json`` and ``assembly.glb`` in ``folder`` (``fresh_folder``).

    Every file's text is made before the folder is cleared and the first is written.
    """
    files = {
        "poses.json": poses_json(names, world_from_part),
        "report.json": report_json(report),
        "assembly.glb": glb_bytes(parts, world_from_part),
    }
    folder = fresh_folder(folder)
    for name, payload in files.items():
        write_atomic(folder / name, payload)
