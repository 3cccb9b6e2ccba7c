import json

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from assembly.core.part import load_mesh
from assembly.fitting.fit import fit
from assembly.fitting.precision import NORMAL_95, plus_minus, symmetry_of
from tests.helpers import MESHES, assemble

NOISE = 0.01  # fandisk's diagonal is about 6.4


def noisy_scan(mesh, truth, noise, seed, keep=0.7):
    """Points of ``mesh`` with the part beyond a random plane cut away, moved by
    ``truth (4, 4)`` and with Gaussian ``noise``."""
    rng = np.random.default_rng(seed)
    points, _ = trimesh.sample.sample_surface(mesh, 4000, seed=seed)
    axis = rng.normal(size=3)
    heights = points @ (axis / np.linalg.norm(axis))
    points = points[heights <= np.quantile(heights, keep)]
    points = points @ truth[:3, :3].T + truth[:3, 3]
    return points + rng.normal(scale=noise, size=points.shape)


def test_the_plus_minus_holds_the_truth_about_95_percent_of_the_time():
    mesh = load_mesh(MESHES / "real" / "fandisk.obj")
    truth = np.eye(4)
    truth[:3, :3] = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix()
    truth[:3, 3] = [4.0, -2.5, 1.0]
    wanted = np.linalg.inv(truth)  # the scan fitted onto the part: part from scan
    inside, noises = [], []
    for seed in range(24):
        result = fit(noisy_scan(mesh, truth, NOISE, seed), mesh)
        assert result.status == "converged" and result.symmetry is None
        error = np.r_[
            result.world_from_part[:3, 3] - wanted[:3, 3],
            Rotation.from_matrix(result.world_from_part[:3, :3] @ wanted[:3, :3].T).as_rotvec(),
        ]
        bounds = plus_minus(result.covariance)
        half = np.r_[bounds["position"], np.radians(bounds["angle"])]
        inside.append(np.abs(error) <= half)
        noises.append(result.noise)
    share = np.mean(inside)
    assert 0.85 <= share <= 1.0, share  # 24 scans x 6 components, 95% expected
    assert np.median(noises) == pytest.approx(NOISE, rel=0.1)


def test_a_partial_scan_of_a_round_peg_converges_up_to_its_spin():
    peg = trimesh.creation.cylinder(radius=10.0, height=60.0, sections=64)
    truth = np.eye(4)
    truth[:3, :3] = Rotation.from_rotvec([0.4, 0.1, -0.3]).as_matrix()
    result = fit(noisy_scan(peg, truth, 0.1, seed=2, keep=0.6), peg)
    assert result.status == "converged"
    assert result.symmetry is not None and result.symmetry.startswith("spin about")
    axis = np.array([float(v) for v in result.symmetry[len("spin about (") : -1].split(",")])
    assert abs(abs(axis @ [0.0, 0.0, 1.0]) - 1.0) < 1e-3  # the peg's axis, its frame
    assert result.noise == pytest.approx(0.1, rel=0.15)


def test_a_spin_a_hair_off_the_origin_leaves_the_position_bounded():
    spin = np.array([[0.0, 0.0, 0.27, 0.0, 0.0, 0.96]])  # mm and radians: 0.28 mm off
    covariance = np.diag([1e-3] * 3 + [1e-8] * 3)
    loose, sized = plus_minus(covariance, spin), plus_minus(covariance, spin, size=200.0)
    assert loose["position"][2] is None  # a quarter of the unit direction, unmeasured
    assert sized["position"] == pytest.approx([NORMAL_95 * np.sqrt(1e-3)] * 3)
    assert sized["angle"][2] is None and sized["angle"][0] is not None
    slide = np.array([[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    assert plus_minus(covariance, slide, size=200.0)["position"][0] is None


def test_symmetries_are_named():
    spin = np.zeros((1, 6))
    spin[0, 5] = -1.0
    slide = np.zeros((1, 6))
    slide[0, 0] = 1.0
    assert symmetry_of(spin) == "spin about (0.000, 0.000, 1.000)"
    assert symmetry_of(slide) == "slide along (1.000, 0.000, 0.000)"
    assert symmetry_of(np.zeros((0, 6))) is None


def test_the_fit_report_gives_noise_covariance_and_symmetry(tmp_path):
    peg = trimesh.creation.cylinder(radius=10.0, height=60.0, sections=64)
    peg.export(tmp_path / "peg.stl")
    np.save(tmp_path / "scan.npy", noisy_scan(peg, np.eye(4), 0.1, seed=3, keep=0.6))
    status, out, err = assemble("fit", tmp_path / "scan.npy", tmp_path / "peg.stl", "-o",
                                tmp_path / "out")  # fmt: skip
    assert status == 0 and "spin about" in out and "noise 0.1" in out, out + err
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["status"] == "converged" and report["symmetry"].startswith("spin about")
    assert np.asarray(report["covariance"]).shape == (6, 6)
    assert set(report["plus_minus"]) == {"position", "angle"}
    assert all(0 < v < 1.0 for v in report["plus_minus"]["position"])
