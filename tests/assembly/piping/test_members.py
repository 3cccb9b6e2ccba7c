"""The member of a family that a route takes: the one nearest the starts, whatever the
parts' start poses."""

import numpy as np
import pytest

from assembly.pipeline.run import run_spec
from assembly.piping.members import whole_svd
from tests.helpers import FACING_NOZZLES

SPOOLS = """
name = "spool pair"
units = "mm"

NOZZLES

[parts.spool]
kind = "pipe"
size = "2"
length = { free = true, min = 50.0, max = 2000.0, start = 500.0 }
START

[parts.closure]
kind = "pipe"
size = "2"
length = { free = true, min = 50.0, max = 2000.0 }
field_fit = true

[[constraints]]
type = "mate"
a = "tank_nozzle.outlet"
b = "spool.inlet"
gap = 3.0
twist = 0

[[constraints]]
type = "mate"
a = "spool.outlet"
b = "closure.inlet"
gap = 3.0
twist = 0

[[constraints]]
type = "mate"
a = "closure.outlet"
b = "pump_nozzle.outlet"
gap = 3.0
twist = 0
"""


@pytest.mark.parametrize(
    "start", ["", "position = [40.0, -30.0, 300.0]\nrotation = [5.0, -8.0, 3.0]"]
)
def test_a_family_takes_the_member_nearest_the_starts_from_any_start_pose(tmp_path, start):
    spec = tmp_path / "spools.toml"
    spec.write_text(SPOOLS.replace("START", start).replace("NOZZLES", FACING_NOZZLES))
    report = run_spec(spec).summary.report
    assert report["status"] == "underconstrained"  # the family is left: nothing is rounded
    solved = {e["parameter"]: e["solved"] for e in report["parameters"]["solved"]}
    assert report["parameters"]["family"] == ["spool.length", "closure.length"]
    assert solved["spool.length"] == pytest.approx(500.0, abs=1e-6)  # its start: not pulled off
    assert solved["closure.length"] == pytest.approx(1000.4 - 200.0 - 500.0 - 9.0, abs=1e-6)


@pytest.mark.parametrize("shape", [(9, 4), (3, 5)])
def test_the_whole_svd_gives_every_right_vector_and_the_turned_right_hand(shape):
    rng = np.random.default_rng(0)
    matrix, right_hand = rng.normal(size=shape), rng.normal(size=(shape[0], 2))
    turned, values, right = whole_svd(matrix, right_hand)
    assert right.shape == (shape[1], shape[1])
    np.testing.assert_allclose(right @ right.T, np.eye(shape[1]), atol=1e-12)
    least = right[: len(values)].T @ (turned / values[:, None])
    np.testing.assert_allclose(least, np.linalg.lstsq(matrix, right_hand, rcond=None)[0])
    np.testing.assert_allclose(matrix @ right[len(values) :].T, 0.0, atol=1e-12)
