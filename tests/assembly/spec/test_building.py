"""Constraints of one type become one term; the problem is the same as one term each."""

import json

import numpy as np
import pytest

from assembly.cli import main as cli
from assembly.solvers import solve
from assembly.spec import build_problem, building, load_spec
from energies.registry import ENERGIES, EnergyType, Key
from tests.helpers import MESHES


def one_term_each(monkeypatch, spec):
    monkeypatch.setattr(building, "_groups", lambda constraints: [[c] for c in constraints])
    return build_problem(spec)


@pytest.mark.parametrize("name", ["demo.toml", "demo_snap.toml"])
def test_grouped_terms_stack_the_same_rows_as_one_term_per_constraint(monkeypatch, name):
    spec = load_spec(MESHES / name)
    if name == "demo_snap.toml":
        from assembly.spec.snap import snap_mates

        for entry, where in snap_mates(spec, 40.0):
            spec.add(entry, where, snapped=True)
    grouped, placement = build_problem(spec)
    kinds = {c.type for c in spec.constraints}
    assert len(grouped.bindings) < len(spec.constraints)
    assert len(grouped.bindings) >= len(kinds)
    single, _ = one_term_each(monkeypatch, spec)
    assert len(single.bindings) == len(spec.constraints)
    state = grouped.initial_state()
    r1, j1 = grouped.evaluate(state)
    r2, j2 = single.evaluate(state)
    np.testing.assert_array_equal(r1, r2)
    assert (j1 != j2).nnz == 0
    a = solve(grouped, "newton", tolerance=1e-8)
    b = solve(single, "newton", tolerance=1e-8)
    assert a.iterations == b.iterations
    for part in spec.parts:
        np.testing.assert_allclose(a.poses[part.name], b.poses[part.name], atol=1e-9)
    worst = placement.residuals(a.residuals)
    assert worst.shape == (len(spec.constraints),)
    np.testing.assert_allclose(worst, [r.max() for r in b.residuals], atol=1e-12)


def test_the_report_lists_every_constraint_in_file_order(tmp_path):
    text = open(MESHES / "demo.toml").read()
    spec = tmp_path / "demo.toml"
    spec.write_text(text.replace('mesh = "', f'mesh = "{MESHES}/'))
    assert cli.main(["run", str(spec), "-o", str(tmp_path / "out")]) == 0
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    loaded = load_spec(spec)
    assert [c["type"] for c in report["constraints"]] == [c.type for c in loaded.constraints]
    assert [c.get("a", c.get("point")) for c in report["constraints"]] == [
        c.keys.get("a", c.keys.get("point")) for c in loaded.constraints
    ]


class Height:
    """A test-only energy: a point's world height is a given value, ``c = z - h``."""

    sides = ("a",)
    uv_sides = ()
    size = 1
    inequality = False

    def __init__(self, points, heights):
        self.points = np.asarray(points, dtype=float).reshape(-1, 3)
        self.count = len(self.points)
        self.heights = np.broadcast_to(np.asarray(heights, dtype=float), (self.count,))

    def values(self, poses, uv=()):
        ((rotation, translation),) = poses
        world = np.einsum("...ij,...j->...i", rotation, self.points) + translation
        return (np.broadcast_to(world, (self.count, 3))[:, 2] - self.heights)[:, None]

    def evaluate(self, poses, uv=()):
        from energies.rotations import point_jacobian
        from energies.terms import Evaluation

        ((rotation, translation),) = poses
        offsets = np.broadcast_to(
            np.einsum("...ij,...j->...i", rotation, self.points), (self.count, 3)
        )
        return Evaluation(self.values(poses), (point_jacobian(offsets)[:, 2:3, :],))


@pytest.fixture
def height(monkeypatch):
    """The test-only energy registered as ``type = "height"``, for one test."""
    entry = EnergyType(
        "height",
        Height,
        (Key("point", "point", side="a"), Key("value", "number")),
        lambda columns, options, count: Height(columns["point"], columns["value"]),
    )
    monkeypatch.setitem(ENERGIES, "height", entry)
    return entry


def test_a_new_energy_is_one_registry_entry_and_works_from_a_spec(tmp_path, spec_file, height):
    text = """
[solver]
tolerance = 1e-16

[parts.base]
mesh = "{pipe}"
fixed = true

[parts.spool]
mesh = "{short}"
position = [3.0, 1.0, 240.0]
rotation = [2.0, 1.0, 0.0]

[[constraints]]
type = "mate"
a = "base.outlet"
b = "spool.inlet"

[[constraints]]
type = "height"
point = "spool.middle"
value = 300.0

[[constraints]]
type = "height"
point = "spool.outlet"
value = 350.0
"""
    spec = spec_file(text)
    assert cli.main(["run", str(spec), "-o", str(tmp_path / "out")]) == 0
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert [c["type"] for c in report["constraints"]] == ["mate", "height", "height"]
    assert all(c["satisfied"] for c in report["constraints"])
    problem, _ = build_problem(load_spec(spec))
    assert sum(isinstance(b.term, Height) for b in problem.bindings) == 1
    poses = json.loads((tmp_path / "out" / "poses.json").read_text())
    assert np.asarray(poses["spool"])[2, 3] == pytest.approx(250.0, abs=1e-6)


def test_a_new_energy_keeps_the_checks_of_its_keys(tmp_path, spec_file, height, capsys):
    text = '[parts.base]\nmesh = "{pipe}"\n\n[[constraints]]\ntype = "height"\npoint = "base.top"\n'
    spec = spec_file(text)
    assert cli.main(["check", str(spec)]) == 2
    assert "constraints[0]: height needs value" in capsys.readouterr().err
    spec.write_text(spec.read_text() + "value = 1.0\n")
    assert cli.main(["check", str(spec)]) == 2
    assert "constraints[0].point: part 'base' has no point 'top'" in capsys.readouterr().err
