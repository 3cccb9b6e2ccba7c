import json
import struct

import numpy as np
import trimesh

from assembly.core.part import Part
from assembly.io.gltf import glb_bytes
from assembly.io.reports import poses_json
from energies.rotations import exp, matrix_from_pose


def test_parts_of_one_mesh_share_it_in_the_glb_one_node_each(tmp_path):
    pipe = trimesh.creation.cylinder(radius=1.0, height=4.0)
    box = trimesh.creation.box()
    parts = [Part(f"p{i}", pipe) for i in range(3)] + [Part("box", box)]
    rng = np.random.default_rng(0)
    poses = np.array([matrix_from_pose(exp(rng.normal(size=3)), rng.normal(size=3)) for _ in parts])
    data = glb_bytes(parts, poses)
    magic, version, length = struct.unpack("<III", data[:12])
    assert (magic, version, length) == (0x46546C67, 2, len(data))
    size, kind = struct.unpack("<II", data[12:20])
    document = json.loads(data[20 : 20 + size])
    assert len(document["meshes"]) == 2
    assert [node["mesh"] for node in document["nodes"]] == [0, 0, 0, 1]
    path = tmp_path / "scene.glb"
    path.write_bytes(data)
    scene = trimesh.load(path, force="scene")
    for part, pose in zip(parts, poses, strict=True):
        transform, geometry = scene.graph[part.name]
        np.testing.assert_allclose(transform, pose, atol=1e-12)
        assert len(scene.geometry[geometry].faces) == len(part.mesh.faces)


def test_poses_json_reads_back_exactly():
    rng = np.random.default_rng(1)
    poses = np.array([matrix_from_pose(exp(rng.normal(size=3)), rng.normal(size=3))] * 2)
    text = poses_json(["a", "b"], poses)
    back = json.loads(text)
    assert list(back) == ["a", "b"]
    np.testing.assert_array_equal(np.array(back["b"]), poses[1])
    assert json.loads(poses_json([], np.zeros((0, 4, 4)))) == {}
