import importlib.util
from pathlib import Path

import pytest

from assembly.core.part import load_mesh

ROOT = Path(__file__).resolve().parents[2]


def load_script(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_generator_writes_the_committed_files_byte_for_byte(tmp_path):
    pytest.importorskip("manifold3d")
    load_script("make_pipe_parts").write(tmp_path)
    written = sorted(p.name for p in tmp_path.iterdir())
    shipped = sorted(
        p.name
        for p in (ROOT / "meshes").iterdir()
        if p.suffix == ".stl" or p.name.endswith(".features.toml")
    )
    assert written == shipped
    for name in written:
        assert (tmp_path / name).read_bytes() == (ROOT / "meshes" / name).read_bytes(), name


@pytest.mark.parametrize("path", sorted((ROOT / "meshes").glob("*.stl")), ids=lambda p: p.stem)
def test_shipped_meshes_are_closed_solids_with_outward_normals(path):
    mesh = load_mesh(path)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0
