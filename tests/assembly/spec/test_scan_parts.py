"""Scans in a spec: a scan part read, a part fitted into it and fixed there, and each
bad scan or fit named in one line before anything is fitted."""

import numpy as np
import pytest
import trimesh

from assembly.core.errors import InputError
from assembly.fitting.sites import FLANGE, flange_pose
from assembly.spec import load_spec
from tests.helpers import assemble, mesh_path

CENTRE = np.array([400.0, -200.0, 900.0])
NORMAL = np.array([1.0, 0.2, 0.1]) / np.linalg.norm([1.0, 0.2, 0.1])


def flange_scan(seed=0, noise=0.2):
    """``(points (n, 3), world_from_part)``: a flange's surface sampled at a pose, with a
    floor under it and noise."""
    rng = np.random.default_rng(seed)
    pose = flange_pose(CENTRE, NORMAL, 0.7)
    flange = trimesh.load(FLANGE, force="mesh").apply_transform(pose)
    points = trimesh.sample.sample_surface(flange, 3000, seed=rng)[0]
    floor = np.column_stack([rng.uniform(-200, 1000, (2000, 2)) + [0, -200], np.zeros(2000)])
    points = np.concatenate([points, floor]) + rng.normal(scale=noise, size=(5000, 3))
    return points, pose


def write(folder, parts, constraints, scan="site.npy"):
    points, pose = flange_scan()
    np.save(folder / "site.npy", points)
    text = f'units = "mm"\n{parts}\n' + constraints
    (folder / "spec.toml").write_text(text)
    return folder / "spec.toml", pose


FLANGE_PART = '[parts.nozzle]\nmesh = "{}"\n'
SCAN_PART = '[parts.site]\nscan = "site.npy"\n'
FIT = (
    '[[constraints]]\ntype = "fit"\npart = "nozzle"\ntarget = "site.points"\n'
    "near = [410.0, -190.0, 905.0]\n"
)


def spec_in(tmp_path, parts=None, constraints=FIT):
    flange = FLANGE_PART.format(mesh_path(tmp_path, "flange_weld_neck"))
    return write(tmp_path, parts if parts is not None else flange + SCAN_PART, constraints)


def test_a_part_fitted_into_a_scan_is_fixed_at_its_pose(tmp_path):
    path, pose = spec_in(tmp_path)
    told = []
    spec = load_spec(path, on_fit=told.append)
    nozzle = spec.part("nozzle")
    assert nozzle.fixed and list(spec.scans) == ["site"] and "site" not in spec.index
    assert len(told) == 1 and told[0].result.status == "converged"
    assert np.linalg.norm(nozzle.world_from_part[:3, 3] - pose[:3, 3]) < 0.1
    facing = nozzle.world_from_part[:3, :3] @ [0.0, 0.0, -1.0]
    assert np.degrees(np.arccos(min(facing @ NORMAL, 1.0))) < 0.1
    assert told[0].points < len(spec.scans["site"].points)  # the region about near only


def test_a_scan_in_other_units_is_converted(tmp_path):
    path, pose = spec_in(tmp_path)
    np.save(tmp_path / "site.npy", flange_scan()[0] / 1000.0)
    path.write_text(path.read_text().replace('scan = "site.npy"', 'scan = "site.npy"\nunits = "m"'))
    spec = load_spec(path)
    assert np.linalg.norm(spec.part("nozzle").world_from_part[:3, 3] - pose[:3, 3]) < 0.1


@pytest.mark.parametrize(
    "change, where, words",
    [
        ("near = [410.0, -190.0, 905.0]", "near = [5000.0, 0.0, 0.0]", "outside scan 'site'"),
        (
            "near = [410.0, -190.0, 905.0]",
            "near = [410.0, -190.0, 905.0]\nradius = 1.0",
            "a fit needs 100 or more",
        ),
        ("near = [410.0, -190.0, 905.0]", "radius = 50.0", "give near"),
        ('target = "site.points"', 'target = "site.surface"', "site.points"),
        ('part = "nozzle"', 'part = "site"', "is a scan"),
        ('part = "nozzle"', 'part = ["site"]', "is unknown"),
        ('target = "site.points"', 'target = "site"', "site.points"),
        ("near = [410.0, -190.0, 905.0]", "samples = 10", "100 samples or more"),
    ],
)
def test_a_bad_fit_into_a_scan_is_one_line(tmp_path, change, where, words):
    path, _ = spec_in(tmp_path, constraints=FIT.replace(change, where))
    with pytest.raises(InputError, match=words) as raised:
        load_spec(path)
    assert "constraints[0]" in str(raised.value) and "\n" not in str(raised.value)


def test_a_scan_that_another_constraint_names_is_bad_input(tmp_path):
    mate = (
        '[[constraints]]\ntype = "point_to_fixed"\npoint = "site.face"\ntarget = [0.0, 0.0, 0.0]\n'
    )
    path, _ = spec_in(tmp_path, constraints=FIT + mate)
    with pytest.raises(InputError, match="is a scan: it is fixed, and only a fit names it"):
        load_spec(path)


@pytest.mark.parametrize(
    "extra, words",
    [
        ('mesh = "x.stl"', "a scan part takes no mesh"),
        ('kind = "pipe"', "a scan part takes no kind"),
        ("fixed = false", "a scan is fixed"),
        ("position = [0.0, 0.0, 0.0]", "takes only scan, units or scale"),
    ],
)
def test_a_scan_part_with_a_mesh_or_a_kind_is_bad_input(tmp_path, extra, words):
    flange = FLANGE_PART.format(mesh_path(tmp_path, "flange_weld_neck"))
    path, _ = spec_in(tmp_path, parts=flange + SCAN_PART + extra + "\n")
    with pytest.raises(InputError, match=words):
        load_spec(path)


def test_a_fitted_part_takes_no_start_pose_and_is_fitted_once(tmp_path):
    flange = FLANGE_PART.format(mesh_path(tmp_path, "flange_weld_neck"))
    path, _ = spec_in(tmp_path, parts=flange + "position = [1.0, 2.0, 3.0]\n" + SCAN_PART)
    with pytest.raises(InputError, match="parts.nozzle.position: a part placed by a fit"):
        load_spec(path)
    path, _ = spec_in(tmp_path, constraints=FIT + FIT)
    with pytest.raises(InputError, match="constraints\\[1\\]: part 'nozzle' is fitted twice"):
        load_spec(path)


def test_a_scan_file_that_holds_no_scan_is_named(tmp_path):
    path, _ = spec_in(tmp_path)
    (tmp_path / "site.npy").write_bytes(b"not a scan")
    with pytest.raises(InputError, match="parts.site.scan: cannot read scan site.npy"):
        load_spec(path)


def test_a_mesh_scan_is_searched_as_a_mesh(tmp_path):
    path, pose = spec_in(tmp_path)
    flange = trimesh.load(FLANGE, force="mesh").apply_transform(pose)
    flange.export(tmp_path / "site.stl")
    path.write_text(path.read_text().replace("site.npy", "site.stl"))
    spec = load_spec(path)
    assert spec.scans["site"].mesh is not None and spec.fits[0].result.status == "converged"
    assert np.linalg.norm(spec.part("nozzle").world_from_part[:3, 3] - pose[:3, 3]) < 0.01


def test_a_bad_scan_fit_through_the_command_writes_nothing(tmp_path):
    path, _ = spec_in(tmp_path, constraints=FIT.replace("910", "9100").replace("905.0", "9050.0"))
    status, out, err = assemble("run", path, "-o", tmp_path / "out")
    assert status == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert "constraints[0].near" in err and "outside scan 'site'" in err
    assert not (tmp_path / "out").exists()


def test_check_names_the_parts_fitted_into_scans(tmp_path):
    path, _ = spec_in(tmp_path)
    status, out, _ = assemble("check", path)
    assert status == 0 and "fitted nozzle into scan site: converged, fixed there" in out


def test_a_mesh_scan_of_too_few_vertices_is_bad_input(tmp_path):
    path, _ = spec_in(tmp_path)
    trimesh.creation.box(extents=[10.0, 10.0, 10.0]).export(tmp_path / "site.stl")
    path.write_text(path.read_text().replace("site.npy", "site.stl"))
    with pytest.raises(InputError, match="parts.site.scan: site.stl holds 8 vertices"):
        load_spec(path)
