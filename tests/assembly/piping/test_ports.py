import numpy as np
import pytest
import trimesh

from assembly.core.part import load_mesh
from assembly.piping.ports import find_ports
from assembly.spec import read_toml
from energies.rotations import exp, matrix_from_pose
from tests.helpers import MESHES

PIPE_PARTS = [
    "pipe_straight_100",
    "pipe_straight_250",
    "pipe_straight_500",
    "elbow_90",
    "elbow_45",
    "tee_equal",
    "reducer_concentric",
    "flange_weld_neck",
    "gasket",
    "cap",
]


def expected(stem, transform=None):
    transform = np.eye(4) if transform is None else transform
    ports = read_toml(MESHES / f"{stem}.features.toml")["ports"]
    return [
        (
            transform[:3, :3] @ p["origin"] + transform[:3, 3],
            transform[:3, :3] @ p["axis"],
            p["radius"],
        )
        for p in ports.values()
    ]


def assert_same_ends(found, wanted, size):
    assert len(found) == len(wanted)
    for origin, axis, radius in wanted:
        matches = [
            f
            for f in found.values()
            if np.linalg.norm(f.port.origin - origin) < 1e-6 * size
            and f.port.axis @ axis > 1 - 1e-9
        ]
        assert len(matches) == 1, (origin, axis)
        assert matches[0].radius == pytest.approx(radius, rel=2e-3)
        assert abs(matches[0].port.up @ matches[0].port.axis) < 1e-12


@pytest.mark.parametrize("stem", PIPE_PARTS)
def test_auto_ports_find_the_ends_of_the_shipped_parts(stem):
    mesh = load_mesh(MESHES / f"{stem}.stl")
    assert_same_ends(find_ports(mesh), expected(stem), mesh.scale)


@pytest.mark.parametrize("stem", PIPE_PARTS)
def test_auto_ports_follow_a_rotated_copy(stem):
    mesh = load_mesh(MESHES / f"{stem}.stl")
    transform = matrix_from_pose(exp([0.3, -1.1, 2.0]), [120.0, -40.0, 7.0])
    moved = mesh.copy().apply_transform(transform)
    assert_same_ends(find_ports(moved), expected(stem, transform), mesh.scale)


@pytest.mark.parametrize(
    "stem", ["pipe_straight_250", "elbow_90", "tee_equal", "reducer_concentric"]
)
def test_auto_ports_survive_a_new_tessellation(stem):
    mesh = load_mesh(MESHES / f"{stem}.stl")
    vertices, faces = trimesh.remesh.subdivide(mesh.vertices, mesh.faces)
    remeshed = trimesh.Trimesh(vertices, faces)
    assert len(remeshed.faces) == 4 * len(mesh.faces)
    assert_same_ends(find_ports(remeshed), expected(stem), mesh.scale)


def test_a_coarser_tessellation_of_another_tool_is_found_too():
    coarse = trimesh.creation.annulus(r_min=20.0, r_max=25.0, height=300.0, sections=24)
    found = find_ports(coarse)
    assert len(found) == 2
    assert sorted(round(f.port.origin[2], 6) for f in found.values()) == [-150.0, 150.0]
    assert all(f.port.axis @ np.sign(f.port.origin) > 0.999 for f in found.values())


@pytest.mark.parametrize("extension", ["obj", "ply"])
@pytest.mark.parametrize("stem", ["elbow_45", "tee_equal", "flange_weld_neck"])
def test_auto_ports_from_obj_and_ply(tmp_path, stem, extension):
    path = tmp_path / f"{stem}.{extension}"
    load_mesh(MESHES / f"{stem}.stl").export(path)
    mesh = load_mesh(path)
    assert_same_ends(find_ports(mesh), expected(stem), mesh.scale)


def test_open_boundary_loops_of_a_mesh_without_end_faces():
    mesh = load_mesh(MESHES / "elbow_90.stl")
    on_an_end = np.zeros(len(mesh.faces), dtype=bool)
    for origin, axis, _ in expected("elbow_90"):
        heights = (mesh.vertices[mesh.faces] - origin) @ axis
        on_an_end |= np.all(np.abs(heights) < 1e-4, axis=1)  # STL stores float32
    open_mesh = mesh.submesh([np.flatnonzero(~on_an_end)], append=True)
    assert not open_mesh.is_watertight
    assert_same_ends(find_ports(open_mesh), expected("elbow_90"), mesh.scale)


def test_parts_without_pipe_ends_have_no_ports():
    assert find_ports(load_mesh(MESHES / "plate.stl")) == {}
    assert find_ports(trimesh.creation.icosphere(3)) == {}
