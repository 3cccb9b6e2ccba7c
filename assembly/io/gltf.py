"""``assembly.glb`` and ``motion.glb``: glTF 2.0 binary (Khronos), written directly as arrays.

Each distinct mesh is stored once and every part is a node, named after it, that points
at its mesh with its ``world_from_part`` as the node matrix, so that a thousand parts
cut from one file cost one mesh; trimesh's scene graph costs tens of microseconds a
node, too much for 100,000 parts."""

import json
import struct
from collections.abc import Sequence

import numpy as np
import trimesh

from assembly.core.part import Part

GLB_MAGIC, JSON_CHUNK, BIN_CHUNK = 0x46546C67, 0x4E4F534A, 0x004E4942

FLOAT, UNSIGNED_INT = 5126, 5125

ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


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


def glb_bytes(
    parts: Sequence[Part],
    world_from_part: np.ndarray,
    tracks: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None,
) -> bytes:
    """A GLB scene of parts ``(P,)`` at poses ``(P, 4, 4)``, one mesh per distinct mesh object.

    ``tracks``: ``{part index: (times (k,), translations (k, 3), rotations (k, 4))}``, an
    animation of those parts (rotations as quaternions, scalar last): their nodes take
    the first keyframe as translation and rotation instead of a matrix, as glTF asks of
    animated nodes, and one animation holds a translation and a rotation channel each.
    """
    meshes: dict[int, tuple[int, trimesh.Trimesh]] = {}
    mesh_of: list[int] = []
    for part in parts:
        mesh_of.append(meshes.setdefault(id(part.mesh), (len(meshes), part.mesh))[0])
    accessors: list[dict] = []
    views: list[dict] = []
    gltf_meshes: list[dict] = []
    chunks: list[bytes] = []
    offset = 0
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
