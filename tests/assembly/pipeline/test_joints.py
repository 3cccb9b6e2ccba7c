"""A run's joints judged by the fabrication tolerances: a mate that misses by no more
than a fitter takes up is satisfied, in any spec, and one beyond them is named."""

import pytest

from assembly.pipeline.run import run_spec
from assembly.pipeline.run_report import judges_mates
from assembly.spec import load_spec
from tests.helpers import FACING_NOZZLES, mesh_path

PIPES = """
name = "too long"
units = "mm"
SOLVER

NOZZLES

[parts.spool]
kind = "pipe"
size = "2"
length = LENGTH

[[constraints]]
type = "mate"
a = "tank_nozzle.outlet"
b = "spool.inlet"
gap = 3.0
twist = 0

[[constraints]]
type = "mate"
a = "spool.outlet"
b = "pump_nozzle.outlet"
gap = 3.0
twist = 0
"""
FITS = 1000.4 - 200.0 - 6.0  # mm: the spool that closes the run


def run(tmp_path, length, solver=""):
    spec = tmp_path / "pipes.toml"
    text = PIPES.replace("LENGTH", str(length)).replace("SOLVER", solver)
    spec.write_text(text.replace("NOZZLES", FACING_NOZZLES))
    return run_spec(spec).summary


@pytest.mark.parametrize("longer, status", [(0.4, "converged"), (2.0, "not_converged")])
def test_a_run_whose_joints_close_within_the_tolerances_converges(tmp_path, longer, status):
    summary = run(tmp_path, FITS + longer)
    report = summary.report
    assert report["status"] == status
    assert report["fabrication"] == {"length": 0.5, "angle": pytest.approx(0.1)}
    misses = [c["position_error"] for c in report["constraints"]]
    assert misses == pytest.approx([longer / 2.0] * 2, rel=1e-3)
    assert [c["within_tolerance"] for c in report["constraints"]] == [longer / 2 <= 0.5] * 2
    beyond = [line for line in summary.lines if "beyond the fabrication tolerances" in line]
    if status == "converged":
        assert not beyond
    else:
        (line,) = beyond
        assert line.startswith("2 joints beyond the fabrication tolerances (0.5 mm, 0.1°): ")
        assert "mate tank_nozzle.outlet spool.inlet misses by 1 mm along +z" in line
        assert "mate spool.outlet pump_nozzle.outlet misses by 1 mm along +z" in line


def test_a_looser_tolerance_accepts_the_longer_spool(tmp_path):
    summary = run(tmp_path, FITS + 2.0, "[solver]\nfabrication_tolerance = 1.5")
    assert summary.report["status"] == "converged"


def test_only_a_spec_whose_lengths_have_units_has_its_mates_judged_by_the_tolerances(tmp_path):
    meshes = (
        f'[parts.pipe]\nmesh = "{mesh_path(tmp_path, "pipe_straight_100")}"\nfixed = true\n'
        f'[parts.elbow]\nmesh = "{mesh_path(tmp_path, "elbow_90")}"\n'
        '[[constraints]]\ntype = "mate"\na = "pipe.outlet"\nb = "elbow.inlet"\n'
    )
    judged = []
    for top in ("", 'units = "mm"\n', "[solver]\nfabrication_tolerance = 0.2\n"):
        spec = tmp_path / "meshes.toml"
        spec.write_text(top + meshes)
        judged.append(judges_mates(load_spec(spec)))
    assert judged == [False, True, True]
    spec.write_text(
        PIPES.replace("LENGTH", "800.0")
        .replace("SOLVER", "")
        .replace("NOZZLES", FACING_NOZZLES)
        .replace('units = "mm"', "")
    )
    assert judges_mates(load_spec(spec))  # parts of a kind are in millimetres
