"""``gap`` on a mate and the ``slope`` constraint, through ``assemble run``."""

import json

import numpy as np
import pytest

from tests.helpers import assemble

GAP = """
[solver]
tolerance = 1e-20
[parts.base]
mesh = "{pipe}"
fixed = true
[parts.spool]
mesh = "{pipe}"
position = [10.0, -4.0, 262.0]
rotation = [0.0, 3.0, 1.0]
[[constraints]]
type = "mate"
a = "base.outlet"
b = "spool.inlet"
twist = 0
gap = 3.2
"""

SLOPE = """
[solver]
tolerance = 1e-20
[parts.drain]
mesh = "{pipe}"
position = [0.0, 0.0, 300.0]
rotation = [0.0, 86.0, 4.0]
[[constraints]]
type = "point_to_fixed"
point = "drain.inlet"
target = [0.0, 0.0, 300.0]
[[constraints]]
type = "slope"
a = "drain.outlet"
value = {grade}
"""


def poses_of(folder):
    return {k: np.asarray(v) for k, v in json.loads((folder / "poses.json").read_text()).items()}


def test_a_mate_gap_leaves_the_origins_that_far_apart_along_the_axis(tmp_path, spec_file):
    status, out, err = assemble("run", spec_file(GAP), "-o", tmp_path / "out")
    assert status == 0, out + err
    spool = poses_of(tmp_path / "out")["spool"]
    np.testing.assert_allclose(spool[:3, 3], [0.0, 0.0, 253.2], atol=1e-6)  # outlet at z = 250
    np.testing.assert_allclose(spool[:3, :3], np.eye(3), atol=1e-8)


@pytest.mark.parametrize("grade", [1.0, 2.5])
def test_a_slope_makes_the_run_fall_at_its_grade(tmp_path, spec_file, grade):
    path = spec_file(SLOPE.replace("{grade}", str(grade)))
    status, out, err = assemble("run", path, "-o", tmp_path / "out")
    assert status == 0, out + err
    axis = poses_of(tmp_path / "out")["drain"][:3, :3] @ [0.0, 0.0, 1.0]
    assert axis[2] == pytest.approx(-np.sin(np.arctan(grade / 100.0)), abs=1e-6)


def test_a_slope_with_a_zero_normal_is_refused(tmp_path, spec_file):
    path = spec_file(SLOPE.replace("{grade}", "1.0") + "normal = [0, 0, 0]\n")
    status, _, err = assemble("check", path)
    assert status == 2 and "constraints[1].normal" in err and err.count("\n") == 1


def test_a_negative_gap_is_refused(tmp_path, spec_file):
    status, _, err = assemble("check", spec_file(GAP.replace("gap = 3.2", "gap = -3")))
    assert status == 2 and "constraints[0].gap" in err and "got -3" in err, err
    assert err.count("\n") == 1


def test_an_up_along_its_axis_is_refused_quoting_what_was_written(tmp_path, spec_file):
    port = "[parts.base.ports.top]\norigin = [0.0, 0.0, 250.0]\naxis = [0.0, 0.0, 1.0]\n"
    text = (GAP + port + "up = [0.0, 0.0, 2.0]\n").replace("base.outlet", "base.top")
    status, _, err = assemble("check", spec_file(text))
    assert status == 2 and "parts.base.ports.top" in err, err
    assert "up [0.0, 0.0, 2.0] is parallel to the axis [0.0, 0.0, 1.0]" in err
