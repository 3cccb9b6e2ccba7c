"""Every method leaves the stationary starts users stumble into, through ``assemble run``."""

import json

import numpy as np
import pytest

from tests.helpers import assemble, mesh_path

FLIPPED = """
name = "flipped straight"
[parts.a]
mesh = "{pipe}"
fixed = true
[parts.b]
mesh = "{pipe}"
position = [30.0, 0.0, 200.0]
rotation = [180.0, 0.0, 0.0]
[[constraints]]
type = "mate"
a = "a.outlet"
b = "b.inlet"
hard = {hard}
"""

PERPENDICULAR = """
name = "perpendicular axis"
[parts.a]
mesh = "{pipe}"
fixed = true
[parts.b]
mesh = "{pipe}"
position = [200.0, 0.0, 0.0]
rotation = [90.0, 0.0, 0.0]
[[constraints]]
type = "axis_parallel"
a = "a.outlet"
b = "b.outlet"
hard = {hard}
[[constraints]]
type = "point_to_fixed"
point = "b.inlet"
target = [200.0, 0.0, 0.0]
hard = {hard}
"""

MIRRORED = """
name = "mirrored elbow"
[parts.a]
mesh = "{pipe}"
fixed = true
[parts.bend]
mesh = "{elbow}"
position = [0.0, 0.0, 100.0]
rotation = [0.0, 0.0, 180.0]
[[constraints]]
type = "mate"
a = "a.outlet"
b = "bend.inlet"
twist = 0.0
hard = {hard}
"""

METHODS = ["newton", "cg", "sd", "sqp", "nlopt:LD_SLSQP"]
HARD = {"sqp", "nlopt:LD_SLSQP"}


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize(
    "spec", [FLIPPED, PERPENDICULAR, MIRRORED], ids=["flipped", "perpendicular", "mirrored"]
)
def test_each_method_leaves_an_exactly_stationary_start(tmp_path, spec, method):
    path = tmp_path / "spec.toml"
    hard = "true" if method in HARD else "false"
    text = spec.format(
        pipe=mesh_path(tmp_path, "pipe_straight_100"),
        elbow=mesh_path(tmp_path, "elbow_90"),
        hard=hard,
    )
    path.write_text(text + "[solver]\ntolerance = 1e-12\nmax_iterations = 1000\n")
    status, out, err = assemble("run", path, "-o", tmp_path / "out", "--method", method)
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert status == 0, out + err
    # a mate without twist leaves the roll about its axis free
    assert report["status"] == ("converged" if spec is MIRRORED else "underconstrained")
    if method not in HARD:  # a hard axis_parallel's own Newton step leaves perpendicular
        assert "stationary start" in report["message"]
    assert max(c["residual"] for c in report["constraints"]) < 1e-5
    poses = json.loads((tmp_path / "out" / "poses.json").read_text())
    moved = np.array(poses[list(poses)[1]])
    if spec is FLIPPED:  # the inlet faces the outlet: the part's +z is the world's +z
        assert moved[2, 2] == pytest.approx(1.0, abs=1e-5)
    if spec is MIRRORED:  # the outlet turns to +x, as twist = 0 places it
        assert moved[0, 0] == pytest.approx(1.0, abs=1e-5)


REPEATED = (
    """
name = "repeated mate"
[parts.a]
mesh = "{pipe}"
fixed = true
[parts.b]
mesh = "{pipe}"
position = [30.0, 10.0, 120.0]
rotation = [10.0, 5.0, 0.0]
"""
    + 2
    * """
[[constraints]]
type = "mate"
a = "a.outlet"
b = "b.inlet"
twist = 0.0
hard = true
"""
)


@pytest.mark.parametrize("method", sorted(HARD))
def test_a_repeated_hard_constraint_is_named_redundant_and_the_run_converges(tmp_path, method):
    path = tmp_path / "spec.toml"
    path.write_text(REPEATED.format(pipe=mesh_path(tmp_path, "pipe_straight_100")))
    status, out, err = assemble("run", path, "-o", tmp_path / "out", "--method", method)
    assert status == 0, out + err
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["status"] == "converged"
    assert report["redundant"] == ["constraints[1] mate"]
    assert max(c["position_error"] for c in report["constraints"]) < 1e-9
