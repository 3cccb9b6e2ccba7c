import json

import numpy as np
import pytest

from assembly.fitting.sites import FLANGE, NECK_RADIUS, WELD_END, flange_pose, site_scan
from tests.helpers import assemble


def test_a_flange_pose_puts_its_face_where_asked():
    normal = np.array([0.6, 0.0, 0.8])
    pose = flange_pose(np.array([10.0, 20.0, 30.0]), normal, spin=0.7)
    np.testing.assert_allclose(pose[:3, 3], [10.0, 20.0, 30.0])
    np.testing.assert_allclose(pose[:3, :3] @ [0.0, 0.0, -1.0], normal, atol=1e-12)
    np.testing.assert_allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-12)


def test_the_scanner_sees_the_sides_of_the_necks_toward_it_only():
    site = site_scan(seed=0, noise=0.0, outliers=0.0)
    for pose in site.flanges:
        local = (site.points - pose[:3, 3]) @ pose[:3, :3]  # the flange's frame
        radial = np.linalg.norm(local[:, :2], axis=1)
        on_neck = (np.abs(radial - NECK_RADIUS) < 0.5) & (local[:, 2] > WELD_END + 20.0)
        assert on_neck.sum() > 20
        outward = np.c_[local[on_neck][:, :2] / radial[on_neck][:, None], np.zeros(on_neck.sum())]
        toward = (site.scanner - site.points[on_neck]) @ pose[:3, :3]
        assert np.all(np.einsum("ij,ij->i", outward, toward) > 0)  # no back face


def test_noise_and_outliers_are_as_asked():
    clean = site_scan(seed=1, noise=0.0, outliers=0.0)
    noisy = site_scan(seed=1, noise=0.5, outliers=0.15)
    assert abs(len(noisy.points) - len(clean.points) / 0.85) <= 1
    on_floor = np.abs(clean.points[:, 2]) < 1e-9  # its top, exactly, without noise
    assert on_floor.sum() > 1000
    # with noise, the floor's top points scatter by it (outliers aside: few that low)
    near_floor = np.abs(noisy.points[:, 2]) < 3.0
    assert np.std(noisy.points[near_floor, 2]) == pytest.approx(0.5, rel=0.1)


@pytest.mark.parametrize("seed", [0, 1])
def test_a_flange_fitted_into_a_site_scan_lands_on_its_face(tmp_path, seed):
    site = site_scan(seed=seed)
    for k, (centre, normal) in enumerate(zip(site.centres, site.normals, strict=True)):
        near = centre + np.random.default_rng(k).normal(scale=20.0, size=3)
        np.save(
            tmp_path / f"region_{k}.npy",
            site.points[np.linalg.norm(site.points - near, axis=1) <= 200.0],
        )
        status, out, err = assemble(
            "fit", FLANGE, tmp_path / f"region_{k}.npy", "-o", tmp_path / f"fit_{k}"
        )
        assert status == 0 and "converged" in out, out + err
        report = json.loads((tmp_path / f"fit_{k}" / "report.json").read_text())
        pose = np.asarray(
            json.loads((tmp_path / f"fit_{k}" / "poses.json").read_text())["flange_weld_neck"]
        )
        facing = pose[:3, :3] @ [0.0, 0.0, -1.0]
        assert np.linalg.norm(pose[:3, 3] - centre) < 0.5  # mm
        assert np.degrees(np.arccos(np.clip(facing @ normal, -1.0, 1.0))) < 0.15
        assert report["noise"] == pytest.approx(0.5, rel=0.2)  # the scan's, estimated
        assert report["symmetry"] is not None  # a flange without bolt holes is round
