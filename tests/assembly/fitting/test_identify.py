"""`assemble identify`: a scan against a library of parts, pruned by size, ranked by fit."""

import json
import shutil

import numpy as np
import pytest
import trimesh

from assembly.core.part import load_mesh
from assembly.fitting.identify import candidates, described, described_part, described_scan
from assembly.fitting.signature import HIGH, LOW, distance
from tests.helpers import MESHES, assemble

FITTINGS = ["pipe_straight_100", "pipe_straight_250", "pipe_straight_500", "elbow_90", "cap"]


def library(folder, stems=FITTINGS):
    folder.mkdir()
    for stem in stems:
        shutil.copy(MESHES / f"{stem}.stl", folder / f"{stem}.stl")
    return folder


def scan_of(stem, path, seed=0, cut=0.3, noise=0.2):
    """A partial noisy scan: a part's surface with a slab of ``cut`` of it cut away,
    turned and moved."""
    mesh = load_mesh(MESHES / f"{stem}.stl")
    rng = np.random.default_rng(seed)
    points, _ = trimesh.sample.sample_surface(mesh, 5000, seed=seed)
    axis = rng.normal(size=3)
    heights = points @ (axis / np.linalg.norm(axis))
    points = points[heights > np.quantile(heights, cut)]
    turn = trimesh.transformations.random_rotation_matrix(rng.random(3))[:3, :3]
    points = points @ turn.T + rng.normal(scale=100.0, size=3)
    np.save(path, points + rng.normal(scale=noise, size=points.shape))
    return path


def identified(tmp_path, scan, folder):
    status, out, err = assemble("identify", scan, folder, "-o", tmp_path / "out", "-k", "3")
    return status, out + err, json.loads((tmp_path / "out" / "report.json").read_text())


@pytest.mark.parametrize("stem", ["pipe_straight_250", "elbow_90"])
def test_a_partial_noisy_scan_is_its_part_and_not_a_look_alike(tmp_path, stem):
    folder = library(tmp_path / "library")
    status, output, report = identified(tmp_path, scan_of(stem, tmp_path / "scan.npy"), folder)
    assert status == 0 and report["status"] == "identified", output
    assert report["candidates"][0]["part"] == stem
    assert report["fitted"] <= 2 and report["screened"] <= 5 and report["pruned"] >= 0
    pose = np.asarray(report["candidates"][0]["pose"])
    assert np.allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-6)


def holed_plate(cells, size, thickness):
    """A watertight plate of square cells: ``cells (rows, cols)`` bool, True where solid,
    each ``size`` wide, ``thickness`` thick; an empty cell inside is a through hole."""
    rows, cols = cells.shape
    vertices, index, faces = [], {}, []

    def vertex(i, j, k):
        if (i, j, k) not in index:
            index[(i, j, k)] = len(vertices)
            vertices.append((j * size, i * size, k * thickness))
        return index[(i, j, k)]

    for i, j in zip(*np.nonzero(cells), strict=True):
        a, b, c, d = (i, j), (i, j + 1), (i + 1, j + 1), (i + 1, j)
        faces += [[vertex(*a, 1), vertex(*b, 1), vertex(*c, 1)]]
        faces += [[vertex(*a, 1), vertex(*c, 1), vertex(*d, 1)]]
        faces += [[vertex(*a, 0), vertex(*c, 0), vertex(*b, 0)]]
        faces += [[vertex(*a, 0), vertex(*d, 0), vertex(*c, 0)]]
        for (di, dj), (p, q) in zip(
            ((-1, 0), (0, 1), (1, 0), (0, -1)), ((a, b), (b, c), (c, d), (d, a)), strict=True
        ):
            ni, nj = i + di, j + dj
            if not (0 <= ni < rows and 0 <= nj < cols and cells[ni, nj]):  # a wall
                faces += [[vertex(*p, 0), vertex(*q, 0), vertex(*q, 1)]]
                faces += [[vertex(*p, 0), vertex(*q, 1), vertex(*p, 1)]]
    return trimesh.Trimesh(np.array(vertices, dtype=float), np.array(faces))


@pytest.mark.parametrize("seed", [0, 3, 4])
def test_a_plate_with_a_hole_beats_a_plain_box_of_its_size_on_its_scan(tmp_path, seed):
    cells = np.ones((5, 9), dtype=bool)
    cells[2, 4] = False
    plate = holed_plate(cells, 25.0, 12.0)
    assert plate.is_watertight and plate.euler_number == 0  # one through hole
    box = trimesh.creation.box(extents=plate.extents)
    box.apply_translation(plate.bounds.mean(axis=0))
    folder = tmp_path / "library"
    folder.mkdir()
    plate.export(folder / "plate.stl")
    box.export(folder / "box.stl")
    rng = np.random.default_rng(seed)
    points, _ = trimesh.sample.sample_surface(plate, 5000, seed=1)
    axis = rng.normal(size=3)
    heights = points @ (axis / np.linalg.norm(axis))
    points = points[heights > np.quantile(heights, 0.3)]
    turn = trimesh.transformations.random_rotation_matrix(rng.random(3))[:3, :3]
    points = points @ turn.T + rng.normal(scale=100.0, size=3)
    np.save(tmp_path / "scan.npy", points + rng.normal(scale=0.7, size=points.shape))
    status, output, report = identified(tmp_path, tmp_path / "scan.npy", folder)
    assert status == 0 and report["status"] == "identified", output
    best, second = report["candidates"][:2]
    assert best["part"] == "plate" and second["part"] == "box", output
    # the box holds nearly as many points, and only the residuals against the noise tell
    assert second["inliers"] > 0.98 and best["noise"] == pytest.approx(0.7, rel=0.15)
    assert best["misfit"] < second["misfit"] and best["score"] < second["score"]


def test_a_scan_of_nothing_in_the_library_is_unknown(tmp_path):
    folder = library(tmp_path / "library")
    ball = trimesh.creation.icosphere(subdivisions=3, radius=40.0)
    points, _ = trimesh.sample.sample_surface(ball, 3000, seed=1)
    np.save(tmp_path / "ball.npy", points)
    status, output, report = identified(tmp_path, tmp_path / "ball.npy", folder)
    assert status == 1 and report["status"] == "unknown", output


def test_two_copies_of_one_part_are_ambiguous(tmp_path):
    folder = library(tmp_path / "library", ["pipe_straight_250", "elbow_90"])
    shutil.copy(folder / "elbow_90.stl", folder / "elbow_90_copy.stl")
    status, output, report = identified(tmp_path, scan_of("elbow_90", tmp_path / "s.npy"), folder)
    assert status == 1 and report["status"] == "ambiguous", output
    assert {c["part"] for c in report["candidates"][:2]} == {"elbow_90", "elbow_90_copy"}


def test_the_first_pass_admits_by_diameter_and_orders_by_signature(tmp_path):
    pipe = load_mesh(MESHES / "pipe_straight_250.stl")
    variants = []
    for scale in ([1.0, 1.0, 1.15], 1.1, [1.0, 1.0, 2.5], 1.25):  # the pipe's axis is z
        variants.append(pipe.copy())
        variants[-1].apply_scale(scale)
    parts = [described_part(mesh) for mesh in [pipe, *variants]]
    scan = described_scan(np.load(scan_of("pipe_straight_250", tmp_path / "scan.npy")))
    # the pipe 2.5 times as long is more than the scan could span; a larger radius
    # shows in the signature, a longer pipe does not
    assert candidates(scan, parts) == [0, 1, 2, 4]
    tiny = described_scan(np.random.default_rng(0).normal(size=(500, 3)))
    assert candidates(tiny, parts) == []
    assert candidates(described_scan(np.ones((50, 3))), parts) == []


def test_a_signature_does_not_turn_with_the_surface():
    points = load_mesh(MESHES / "elbow_90.stl").sample(3000, seed=np.random.default_rng(0))
    turn = trimesh.transformations.random_rotation_matrix(np.random.default_rng(1).random(3))
    moved = points @ turn[:3, :3].T + 1000.0
    a, b = described_part_points(points), described_part_points(moved)
    assert a.diameter == pytest.approx(b.diameter, rel=0.05)
    assert distance(a.signature, b.signature) < 0.05


def described_part_points(points):
    return described(points, LOW, HIGH)


def test_a_bad_library_gives_one_line(tmp_path):
    (tmp_path / "empty").mkdir()
    np.save(tmp_path / "scan.npy", np.random.default_rng(0).normal(size=(100, 3)))
    status, _, err = assemble("identify", tmp_path / "scan.npy", tmp_path / "empty")
    assert status == 2 and err.count("\n") == 1 and "holds no mesh files" in err


def test_a_library_that_names_two_parts_alike_is_refused(tmp_path):
    folder = library(tmp_path / "folder", ["elbow_90", "cap"])
    trimesh.load(MESHES / "cap.stl").export(folder / "elbow_90.obj")
    manifest = tmp_path / "library.toml"
    manifest.write_text(
        f'[[parts]]\nname = "elbow"\nmesh = "{MESHES / "elbow_90.stl"}"\n'
        f'[[parts]]\nname = "elbow"\nmesh = "{MESHES / "cap.stl"}"\n'
    )
    scan = scan_of("cap", tmp_path / "scan.npy")
    for given, expected in [
        (folder, "library: elbow_90.obj and elbow_90.stl share the name elbow_90"),
        (manifest, "parts[1].name: 'elbow' names parts[0] already"),
    ]:
        status, _, err = assemble("identify", scan, given, "-o", tmp_path / "out")
        assert status == 2 and err.count("\n") == 1 and expected in err, err
        assert not (tmp_path / "out").exists()
