"""Output folders read back: a damaged scene is an ``InputError`` naming it."""

import json
import struct

import numpy as np
import pytest
import trimesh

from assembly.core.errors import InputError
from assembly.core.part import Part
from assembly.io.gltf import glb_bytes
from assembly.io.readback import read_scene


def with_index(data, value):
    """The GLB ``data`` with the first vertex index of its first mesh set to ``value``."""
    size = struct.unpack("<I", data[12:16])[0]
    document = json.loads(data[20 : 20 + size])
    accessor = document["accessors"][document["meshes"][0]["primitives"][0]["indices"]]
    view = document["bufferViews"][accessor["bufferView"]]
    at = 20 + size + 8 + view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
    assert accessor["componentType"] == 5125  # unsigned 32-bit indices
    return data[:at] + struct.pack("<I", value) + data[at + 4 :]


def test_a_scene_whose_face_names_a_missing_vertex_is_refused(tmp_path):
    box = trimesh.creation.box()
    data = glb_bytes([Part("box", box)], np.eye(4)[None])
    (tmp_path / "motion.glb").write_bytes(data)
    assert len(read_scene(tmp_path, "motion.glb")[0]) == 1
    (tmp_path / "motion.glb").write_bytes(with_index(data, 52858))
    with pytest.raises(InputError, match="a face names vertex 52858 of 8"):
        read_scene(tmp_path, "motion.glb")
