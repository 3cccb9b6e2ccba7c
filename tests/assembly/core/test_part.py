import numpy as np
import pytest
import trimesh

from assembly.core.part import Part, Port, load_mesh
from assembly.core.problem import Problem


def test_a_multi_body_file_loads_as_one_mesh(tmp_path):
    scene = trimesh.Scene()
    scene.add_geometry(trimesh.creation.box(), geom_name="one")
    scene.add_geometry(trimesh.creation.icosphere(1).apply_translation([3, 0, 0]), geom_name="two")
    path = tmp_path / "two.glb"
    scene.export(path)
    part = Part.from_file("pair", path)
    assert isinstance(part.mesh, trimesh.Trimesh)
    assert len(part.mesh.faces) == 12 + 80


def test_a_file_without_triangles_is_refused(tmp_path):
    path = tmp_path / "points.ply"
    trimesh.PointCloud(np.random.default_rng(0).normal(size=(10, 3))).export(path)
    with pytest.raises(ValueError, match="no triangles"):
        load_mesh(path)


def test_a_face_naming_a_vertex_the_file_does_not_hold_is_refused(tmp_path):
    (tmp_path / "bad.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 4\n"
        "property float x\nproperty float y\nproperty float z\n"
        "element face 2\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n3 0 1 9\n"
    )
    with pytest.raises(ValueError, match="a face names vertex 9 of 4"):
        load_mesh(tmp_path / "bad.ply")


def test_features_and_pose():
    part = Part(
        "tee",
        trimesh.creation.box(),
        ports={"run": Port.make([0, 0, 0.5], [0, 0, 2], up=[1, 0, 1])},
        points={"tip": [0.1, 0.2, 0.3]},
    )
    np.testing.assert_allclose(part.ports["run"].axis, [0, 0, 1])
    np.testing.assert_allclose(part.ports["run"].up, [1, 0, 0])
    np.testing.assert_allclose(part.point("run"), [0, 0, 0.5])
    np.testing.assert_allclose(part.point("tip"), [0.1, 0.2, 0.3])
    assert part.surface("mesh") is part.implicit
    assert part.implicit is part.implicit
    assert part.feature_names() == ["mesh", "run", "tip"]
    assert part.size == pytest.approx(np.sqrt(3.0))


def test_a_non_rigid_pose_is_refused():
    with pytest.raises(ValueError):
        Problem(
            [Part("bad", trimesh.creation.box(), world_from_part=np.diag([2.0, 1.0, 1.0, 1.0]))]
        )
    with pytest.raises(ValueError):
        Port.make([0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError):
        Port.make([0, 0, 0], [0, 0, 1], up=[0, 0, 3])
