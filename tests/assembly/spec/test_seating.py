"""Faces seated on real CAD meshes by ``surface_contact`` from rough starts, by newton."""

import numpy as np
import pytest
import trimesh

from assembly.solvers import solve
from assembly.spec import load_spec
from assembly.spec.building import build_problem
from energies.implicit import MeshImplicit
from tests.helpers import MESHES, REAL

BLOCK = (0.24, 0.24, 0.2)  # its footprint, turned any way, within 0.17 of its centre


def clear_spot(mesh, half):
    """A point of the largest upward face with solid below and nothing above, ``half`` around."""
    up = np.flatnonzero(mesh.facets_normal[:, 2] > 1 - 1e-9)
    face = up[np.argmax(mesh.facets_area[up])]
    height = mesh.vertices[mesh.faces[mesh.facets[face][0]]][0, 2]
    centres = mesh.triangles_center[mesh.facets[face]]
    implicit = MeshImplicit(mesh)
    grid = np.stack(np.meshgrid(*[np.linspace(-half, half, 7)] * 2), -1).reshape(-1, 2)
    footprint = np.column_stack([grid, np.zeros(len(grid))])
    order = np.argsort(np.linalg.norm(centres[:, :2] - centres[:, :2].mean(0), axis=1))
    for centre in centres[order]:
        spot = np.array([centre[0], centre[1], height])
        below = implicit.query(spot + footprint - [0, 0, 0.01]).value
        above = implicit.query(spot + footprint + [0, 0, 0.01]).value
        near = np.all(np.abs(mesh.vertices[:, :2] - spot[:2]) < half + 0.05, axis=1)
        if np.all(below < 0) and np.all(above > 0) and np.all(mesh.vertices[near, 2] <= height):
            return spot
    raise AssertionError("no clear spot on the mesh's top face")


def starts(seed, count=3):
    """``count`` rotation vectors of up to 30 degrees and unit offsets in the upper half space."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        axis = rng.normal(size=3)
        offset = rng.normal(size=3)
        offset[2] = abs(offset[2])
        yield axis / np.linalg.norm(axis) * rng.uniform(5.0, 30.0), offset / np.linalg.norm(offset)


def write_block(folder):
    trimesh.creation.box(extents=BLOCK).export(folder / "block.stl")
    (folder / "block.features.toml").write_text(
        "[surfaces]\nbottom = { plane = { point = [0.0, 0.0, -0.1], normal = [0.0, 0.0, -1.0] } }\n"
    )


def solve_spec(path):
    spec = load_spec(path)
    problem, _ = build_problem(spec)
    result = solve(problem, "newton", tolerance=1e-12)
    return spec, problem.world_from_part(result.state), result


def deepest(result, diagonal):
    """Deepest sample of ``no_penetration`` inside the other part, over its diagonal."""
    return float(result.residuals[1].max()) / diagonal


@pytest.mark.parametrize("penetration", [False, True], ids=["contact", "with_no_penetration"])
@pytest.mark.parametrize("stem", ["idler_riser", "featuretype"])
def test_a_block_seats_flat_on_a_cad_part(tmp_path, stem, penetration):
    mesh = trimesh.load(REAL / f"{stem}.STL", force="mesh")
    spot = clear_spot(mesh, half=0.24)
    write_block(tmp_path)
    size = float(np.linalg.norm(BLOCK))
    for rotation, offset in starts(seed=len(stem)):
        position = spot + [0.0, 0.0, 0.1] + size * np.array([0.1, 0.1, 1.0]) * offset
        text = f"""
[parts.base]
mesh = "{REAL / f"{stem}.STL"}"
fixed = true
[parts.block]
mesh = "block.stl"
position = {position.tolist()}
rotation = {rotation.tolist()}
[[constraints]]
type = "surface_contact"
a = "block.bottom"
b = "base.mesh"
"""
        if penetration:
            text += (
                '[[constraints]]\ntype = "no_penetration"\na = "block"\nb = "base"\nsamples = 500\n'
            )
        (tmp_path / "spec.toml").write_text(text)
        spec, poses, result = solve_spec(tmp_path / "spec.toml")
        assert result.status == "converged", result.brief_report()
        assert poses[1][2, 2] == pytest.approx(1.0, abs=1e-6)  # the bottom faces down
        assert poses[1][2, 3] == pytest.approx(spot[2] + 0.1, abs=1e-5)  # on the face
        if penetration:
            assert deepest(result, spec.parts[0].implicit.scale) < 1e-6


@pytest.mark.parametrize("penetration", [False, True], ids=["contact", "with_no_penetration"])
@pytest.mark.parametrize("stem", ["idler_riser", "featuretype"])
def test_a_cad_part_seats_flat_on_the_shipped_plate(tmp_path, stem, penetration):
    mesh = trimesh.load(REAL / f"{stem}.STL", force="mesh")
    size = float(np.linalg.norm(mesh.extents))
    for rotation, offset in starts(seed=len(stem) + 1):
        position = np.array([0.0, 0.0, -mesh.bounds[0, 2]]) + size * offset
        text = f"""
[parts.plate]
mesh = "{MESHES / "plate.stl"}"
fixed = true
[parts.part]
mesh = "{REAL / f"{stem}.STL"}"
position = {position.tolist()}
rotation = {rotation.tolist()}
[[constraints]]
type = "surface_contact"
a = "plate.top"
b = "part.mesh"
"""
        if penetration:
            text += (
                '[[constraints]]\ntype = "no_penetration"\na = "part"\nb = "plate"\nsamples = 500\n'
            )
        (tmp_path / "spec.toml").write_text(text)
        spec, poses, result = solve_spec(tmp_path / "spec.toml")
        assert result.status == "converged", result.brief_report()
        assert poses[1][2, 2] == pytest.approx(1.0, abs=1e-6)  # its bottom face on the plate
        assert poses[1][2, 3] == pytest.approx(-mesh.bounds[0, 2], abs=1e-5)
        if penetration:
            assert deepest(result, spec.parts[0].implicit.scale) < 1e-6
