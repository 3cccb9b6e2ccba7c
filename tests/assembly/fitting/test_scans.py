"""Reading scans: every damaged or out-of-range file is refused with its reason, in
bounded time, and a whole file of any supported kind is read."""

import subprocess
import sys

import laspy
import numpy as np
import pytest
import trimesh

from assembly.core.limits import MAX_MAGNITUDE
from assembly.fitting.scans import Cloud, load_surface


def spread_points(count=200, seed=0):
    return np.random.default_rng(seed).normal(size=(count, 3)) * 100.0


@pytest.mark.parametrize("version, point_format", [("1.2", 3), ("1.4", 6)])
def test_a_whole_las_file_is_read(tmp_path, version, point_format):
    points = spread_points()
    header = laspy.LasHeader(point_format=point_format, version=version)
    header.scales = [1e-6] * 3
    header.offsets = points.min(axis=0)
    las = laspy.LasData(header)
    las.x, las.y, las.z = points.T
    las.write(tmp_path / "scan.las")
    cloud = load_surface(tmp_path / "scan.las")
    assert isinstance(cloud, Cloud)
    assert np.allclose(cloud.points, points, atol=1e-5)


@pytest.mark.parametrize("seed", range(3))
def test_a_las_signature_before_garbage_is_refused_at_once(tmp_path, seed):
    scan = tmp_path / "scan.las"
    scan.write_bytes(b"LASF" + np.random.default_rng(seed).bytes(400))
    read = "import sys; from assembly.fitting.scans import load_surface; load_surface(sys.argv[1])"
    done = subprocess.run(
        [sys.executable, "-c", read, str(scan)], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 1
    assert "ValueError: its header" in done.stderr.strip().splitlines()[-1]


def test_a_truncated_las_file_is_refused(tmp_path):
    points = spread_points()
    header = laspy.LasHeader(point_format=3, version="1.2")
    las = laspy.LasData(header)
    las.x, las.y, las.z = points.T
    las.write(tmp_path / "whole.las")
    (tmp_path / "cut.las").write_bytes((tmp_path / "whole.las").read_bytes()[:-100])
    with pytest.raises(ValueError, match="promises 200 points"):
        load_surface(tmp_path / "cut.las")


def test_an_array_of_complex_numbers_is_refused(tmp_path):
    np.save(tmp_path / "scan.npy", spread_points().astype(complex))
    with pytest.raises(ValueError, match="real numbers.*complex128"):
        load_surface(tmp_path / "scan.npy")


def test_a_cloud_beyond_the_largest_coordinate_is_refused(tmp_path):
    np.savetxt(tmp_path / "scan.xyz", spread_points() * MAX_MAGNITUDE)
    with pytest.raises(ValueError, match="beyond"):
        load_surface(tmp_path / "scan.xyz")


def unit_normals_but_one(count, row):
    """``(count, 3)`` normals along +z, the one of ``row`` not a number."""
    normals = np.tile([0.0, 0.0, 1.0], (count, 1))
    normals[row] = np.nan
    return normals


def test_a_normal_that_is_not_a_number_is_refused(tmp_path):
    points = spread_points()
    normals = unit_normals_but_one(len(points), 7)
    np.save(tmp_path / "scan.npy", np.hstack([points, normals]))
    with pytest.raises(ValueError, match="normal is not a finite number"):
        load_surface(tmp_path / "scan.npy")


def test_a_ply_cloud_with_a_normal_that_is_not_a_number_is_refused(tmp_path):
    points = spread_points()
    normals = unit_normals_but_one(len(points), 3)
    vertex = "\n".join(" ".join(f"{v}" for v in row) for row in np.hstack([points, normals]))
    (tmp_path / "scan.ply").write_text(
        "ply\nformat ascii 1.0\n"
        f"element vertex {len(points)}\n"
        "property float x\nproperty float y\nproperty float z\n"
        "property float nx\nproperty float ny\nproperty float nz\n"
        f"end_header\n{vertex}\n"
    )
    assert isinstance(trimesh.load(tmp_path / "scan.ply", process=False), trimesh.PointCloud)
    with pytest.raises(ValueError, match="normal is not a finite number"):
        load_surface(tmp_path / "scan.ply")


def test_a_file_of_points_of_two_coordinates_is_refused(tmp_path):
    rows = spread_points()[:, :2]
    (tmp_path / "scan.obj").write_text("".join(f"v {x} {y}\n" for x, y in rows))
    with pytest.raises(ValueError, match=r"expected points of 3 coordinates"):
        load_surface(tmp_path / "scan.obj")
