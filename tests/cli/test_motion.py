"""`assemble motion` as a user runs it: a peg into a bore, a key out from under a lid,
a key shut in a box, and the demo, with its files checked."""

import csv
import json

import numpy as np
import pytest
import trimesh
from PIL import Image
from scipy.spatial.transform import Rotation

from assembly.dynamics.motion.path import PathProblem
from tests.helpers import MESHES, assemble, validate_glb, validator

CONTACT = -0.1  # mm: the deepest a part may touch another on the fine grid

PEG = """name = "peg in a hole"
[solver]
tolerance = 1e-12
[parts.cup]
mesh = "cup.stl"
fixed = true
ports = { bore = { origin = [0.0, 0.0, 10.0], axis = [0.0, 0.0, 1.0] } }
[parts.peg]
mesh = "peg.stl"
position = [30.0, 20.0, 80.0]
rotation = [0.0, 40.0, 0.0]
ports = { tip = { origin = [0.0, 0.0, 0.0], axis = [0.0, 0.0, -1.0] } }
[[constraints]]
type = "mate"
a = "cup.bore"
b = "peg.tip"
"""

KEY = """name = "key under a lid"
[solver]
tolerance = 1e-12
[parts.case]
mesh = "case.stl"
fixed = true
ports = { seat = { origin = [12.0, 15.0, 10.0], axis = [0.0, 0.0, 1.0], up = [1.0, 0.0, 0.0] } }
[parts.key]
mesh = "key.stl"
position = [14.0, 16.0, 12.0]
ports = { bottom = { origin = [0.0, 0.0, 0.0], axis = [0.0, 0.0, -1.0], up = [1.0, 0.0, 0.0] } }
[[constraints]]
type = "mate"
a = "case.seat"
b = "key.bottom"
twist = 0
"""


def box(low, high):
    out = trimesh.creation.box(extents=np.subtract(high, low))
    out.apply_translation(np.add(low, high) / 2.0)
    return out


def peg_spec(folder):
    """A 10 mm shaft with a 15 mm shoulder into a 10.5 mm bore, 40 mm deep: 0.5 mm
    radial clearance, the shoulder seated on the cup."""
    cup = [(0, 0), (40, 0), (40, 60), (10.5, 60), (10.5, 10), (0, 10), (0, 0)]
    peg = [(0, 0), (10, 0), (10, 50), (15, 50), (15, 55), (0, 55), (0, 0)]
    for name, profile in (("cup", cup), ("peg", peg)):
        mesh = trimesh.creation.revolve(np.array(profile, dtype=float), sections=64)
        mesh.export(folder / f"{name}.stl")
    (folder / "peg.toml").write_text(PEG)
    return folder / "peg.toml"


def key_spec(folder, closed=False):
    """A 30 mm key in a case, under a lid over a third of its opening (all of it where
    ``closed``): it leaves sideways first, then up."""
    lid = (130, 50, 60) if closed else (50, 50, 60)
    case = [
        box((0, 0, 0), (140, 60, 10)),
        box((0, 0, 10), (10, 60, 50)),
        box((130, 0, 10), (140, 60, 50)),
        box((10, 0, 10), (130, 10, 50)),
        box((10, 50, 10), (130, 60, 50)),
        box((10, 10, 50), lid),
    ]
    trimesh.util.concatenate(case).export(folder / "case.stl")
    box((0, 0, 0), (30, 30, 30)).export(folder / "key.stl")
    (folder / "key.toml").write_text(KEY)
    return folder / "key.toml"


def motion(spec, folder, *extra):
    status, out, err = assemble("motion", spec, "-o", folder, "--no-render", *extra)
    report = json.loads((folder / "report.json").read_text())
    return status, out + err, report


def rows_of(folder):
    with open(folder / "motion.csv") as stream:
        rows = list(csv.DictReader(stream))
    parts = {}
    for row in rows:
        parts.setdefault(row["part"], []).append([float(row[k]) for k in list(row)[1:]])
    return {name: np.array(values) for name, values in parts.items()}


def test_a_peg_goes_into_its_bore_clear_of_the_walls(tmp_path):
    spec = peg_spec(tmp_path)
    for extra, folder in (((), tmp_path / "exploded"), (("--from-layout",), tmp_path / "layout")):
        status, output, report = motion(spec, folder, *extra)
        assert status == 0 and report["status"] == "converged", output
        (flight,) = report["parts"]
        assert flight["part"] == "peg" and flight["clearance"] >= CONTACT
        np.testing.assert_allclose(flight["direction"], [0.0, 0.0, -1.0], atol=1e-9)
    # from the layout, tilted beside the cup, the straight interpolation cuts the wall
    assert flight["straight_clearance"] < -5.0


def test_motion_of_a_runs_folder_is_that_of_its_spec(tmp_path):
    spec = peg_spec(tmp_path)
    assemble("run", spec, "-o", tmp_path / "run")
    status, output, report = motion(tmp_path / "run", tmp_path / "out")
    assert status == 0 and [p["part"] for p in report["parts"]] == ["peg"], output
    _, _, direct = motion(spec, tmp_path / "direct")
    assert report["parts"][0]["effort"] == pytest.approx(direct["parts"][0]["effort"], rel=1e-3)
    status, _, err = assemble("motion", tmp_path / "run", "--from-layout", "-o", tmp_path / "x")
    assert status == 2 and "holds no layout" in err


def test_a_key_under_a_lid_leaves_by_a_dog_leg_that_the_straight_line_cuts(tmp_path):
    status, output, report = motion(key_spec(tmp_path), tmp_path / "out")
    assert status == 0, output
    (flight,) = report["parts"]
    assert flight["straight_clearance"] < -1.0  # the interpolation runs through the lid
    assert flight["clearance"] >= CONTACT  # ours does not
    rows = rows_of(tmp_path / "out")["key"]
    highest = rows[np.argmax(rows[:, 3]), 1:4]
    assert highest[0] > 50.0  # over the open part of the case, beyond the lid's edge at 50


def test_a_part_with_no_way_out_is_named(tmp_path):
    status, output, report = motion(key_spec(tmp_path, closed=True), tmp_path / "out")
    assert status == 1 and report["status"] == "stuck" and report["stuck"] == ["key"], output
    assert "no way out for: key" in output


def test_the_dynamics_recomputed_from_the_csv_give_the_reported_effort(tmp_path):
    status, output, report = motion(key_spec(tmp_path), tmp_path / "out")
    (flight,) = report["parts"]
    rows = rows_of(tmp_path / "out")["key"]
    t, x, q = rows[:, 0], rows[:, 1:4], rows[:, 4:8]
    h = t[1] - t[0]
    rotations = Rotation.from_quat(q).as_matrix()
    com, inertia = np.array(flight["center_of_mass"]), np.array(flight["inertia"])
    centres = x + rotations @ com
    forces = flight["mass"] * (centres[2:] - 2 * centres[1:-1] + centres[:-2]) / h**2
    phi = Rotation.from_matrix(rotations[1:] @ np.swapaxes(rotations[:-1], 1, 2)).as_rotvec()
    world = rotations[:-1] @ inertia @ np.swapaxes(rotations[:-1], 1, 2)
    momentum = np.einsum("jab,jb->ja", world, phi) / h
    torques = (momentum[1:] - momentum[:-1]) / h
    effort = h * (np.sum(forces**2) + np.sum(torques**2) / flight["length"] ** 2) * 1e-6
    assert effort == pytest.approx(flight["effort"], rel=1e-8)
    np.testing.assert_allclose(x[0], x[1], atol=1e-9)  # at rest at the start
    np.testing.assert_allclose(x[-2], x[-1], atol=1e-9)  # and at the end


def test_motion_glb_is_animated_and_passes_the_khronos_validator(tmp_path):
    status, out, err = assemble("motion", peg_spec(tmp_path), "-o", tmp_path / "out")
    assert status == 0, out + err
    with Image.open(tmp_path / "out" / "motion.gif") as gif:
        assert gif.n_frames == 18  # six a flight and twelve more
    path = tmp_path / "out" / "motion.glb"
    scene = trimesh.load(path, force="scene")
    assert {"cup", "peg"} <= set(scene.graph.nodes)
    if validator() is None:
        pytest.skip("gltf-validator (npm) not installed")
    done, report = validate_glb(path)
    assert done.returncode == 0, done.stdout + done.stderr
    assert report["info"]["animationCount"] == 1


def test_the_demo_is_flown_into_place_without_interpenetration(tmp_path):
    status, output, report = motion(MESHES / "demo.toml", tmp_path / "out")
    assert status == 0 and report["status"] == "converged", output
    assert len(report["parts"]) == 25 and not report["stuck"]
    assert min(p["clearance"] for p in report["parts"]) >= CONTACT
    done, _, _ = assemble("run", MESHES / "demo.toml", "-o", tmp_path / "run")
    poses = json.loads((tmp_path / "run" / "poses.json").read_text())
    for name, rows in rows_of(tmp_path / "out").items():
        pose = np.asarray(poses[name])
        np.testing.assert_allclose(rows[-1, 1:4], pose[:3, 3], atol=1e-6)
        rotation = Rotation.from_quat(rows[-1, 4:8]).as_matrix()
        np.testing.assert_allclose(rotation, pose[:3, :3], atol=1e-6)


def test_paths_need_five_samples():
    with pytest.raises(ValueError, match="5 samples"):
        PathProblem(None, np.eye(4), np.eye(4), 1.0, 4)


def test_each_flight_is_told_as_it_is_planned_and_its_folder_can_be_viewed(tmp_path, monkeypatch):
    from assembly.pipeline import progress
    from assembly.pipeline.motion import fly_in

    class Kept:
        lines = []

        def line(self, text):
            self.lines.append(text)

    monkeypatch.setattr(progress, "STAGE_SECONDS", 0.0)  # every step told, however quick
    outcome = fly_in(peg_spec(tmp_path), tmp_path / "out", render=False, progress=Kept())
    assert outcome.summary.status == "converged" and outcome.summary.lines[0].endswith(" s"), (
        outcome.summary.lines
    )
    assert any(line.startswith("flew peg (1 of 1), converged: ") for line in Kept.lines)
    status, out, err = assemble("view", tmp_path / "out")
    assert status == 0 and out == f"no display: wrote {tmp_path / 'out' / 'view.png'}\n", err
    assert Image.open(tmp_path / "out" / "view.png").size == (1280, 960)


def test_view_of_a_damaged_motion_folder_is_one_line(tmp_path):
    spec = peg_spec(tmp_path)
    motion(spec, tmp_path / "out")
    (tmp_path / "out" / "motion.glb").write_bytes(b"glTF not really")
    status, _, err = assemble("view", tmp_path / "out")
    assert status == 2 and err.count("\n") == 1 and "motion.glb: scene: cannot read" in err


@pytest.mark.parametrize("floor", ["30", "1e308"])
def test_a_floor_above_a_part_s_place_or_past_any_height_is_refused(tmp_path, floor):
    status, _, err = assemble(
        "motion", peg_spec(tmp_path), "--floor", floor, "-o", tmp_path / "out", "--no-render"
    )
    assert status == 2 and len(err.strip().splitlines()) == 1, err
    assert "--floor: " in err and not (tmp_path / "out").exists()
    assert ("above the place of peg" in err) == (floor == "30")


def test_no_part_is_flown_into_an_assembly_whose_solve_failed(tmp_path):
    spec = peg_spec(tmp_path)
    spec.write_text(spec.read_text().replace("[solver]\n", "[solver]\nmax_iterations = 1\n"))
    status, out, report = motion(spec, tmp_path / "out")
    assert status == 1 and report["status"] == "not_converged" and report["parts"] == []
    assert "the assembly's solve ended not_converged, so no part was flown" in out
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["report.json"]
    status, _, err = assemble("view", tmp_path / "out")
    assert status == 2 and "nothing to show: the assembly's solve ended" in err
