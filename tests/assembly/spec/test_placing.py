"""Start poses from the mates: a free part with no pose is put where its mate to a placed
neighbour holds it, before any solve."""

import numpy as np

from assembly.spec import build_problem, load_spec
from tests.helpers import MESHES, assemble, mesh_path


def placed(tmp_path, text):
    """The spec written beside the meshes, loaded, its problem built: ``(spec, the
    largest residual of any constraint at the start poses)``."""
    path = tmp_path / "spec.toml"
    path.write_text(
        text.replace("{pipe}", mesh_path(tmp_path, "pipe_straight_250")).replace(
            "{elbow}", mesh_path(tmp_path, "elbow_90")
        )
    )
    spec = load_spec(path)
    problem, _ = build_problem(spec)
    residuals = problem.instance_residuals(problem.initial_state())
    return spec, max(float(r.max()) for r in residuals)


CHAIN = """
units = "mm"
[parts.base]
mesh = "{pipe}"
fixed = true
position = [100.0, -20.0, 5.0]
rotation = [10.0, 20.0, 30.0]
[parts.elbow]
mesh = "{elbow}"
[parts.spool]
mesh = "{pipe}"
[[constraints]]
type = "mate"
a = "base.outlet"
b = "elbow.inlet"
twist = 90
gap = 3.0
[[constraints]]
type = "mate"
a = "spool.inlet"
b = "elbow.outlet"
twist = 30
"""


def test_a_chain_with_no_positions_starts_where_its_mates_hold_it(tmp_path):
    spec, worst = placed(tmp_path, CHAIN)
    assert spec.placed == ["elbow", "spool"] and spec.unreached == []
    # the gap, the twist, and a mate written from the unplaced side all hold already
    assert worst < 1e-9


def test_a_given_pose_is_kept(tmp_path):
    spec, _ = placed(
        tmp_path, CHAIN.replace("[parts.spool]\n", "[parts.spool]\nposition = [1.0, 2.0, 3.0]\n")
    )
    assert spec.placed == ["elbow"]
    np.testing.assert_allclose(spec.world_from_part[spec.index["spool"]][:3, 3], [1.0, 2.0, 3.0])


def test_a_point_to_point_moves_the_part_so_the_points_meet(tmp_path):
    text = """
[parts.base]
mesh = "{pipe}"
fixed = true
rotation = [0.0, 90.0, 0.0]
[parts.spool]
mesh = "{pipe}"
rotation = [0.0, 0.0, 45.0]
[[constraints]]
type = "point_to_point"
a = "base.outlet"
b = "spool.inlet"
"""
    spec, worst = placed(tmp_path, text)
    assert spec.placed == [] and worst > 1.0  # a rotation is a pose: the spool stays
    spec, worst = placed(tmp_path, text.replace("rotation = [0.0, 0.0, 45.0]\n", ""))
    assert spec.placed == ["spool"] and worst < 1e-9


def test_parts_no_walk_reaches_stay_and_are_named(tmp_path):
    text = CHAIN.replace(
        'a = "base.outlet"\nb = "elbow.inlet"', 'a = "spool.outlet"\nb = "elbow.inlet"'
    )
    spec, _ = placed(tmp_path, text)
    assert spec.unreached == ["elbow"] and spec.placed == ["spool"]


def test_a_free_length_places_its_far_end_at_the_start(tmp_path):
    text = """
units = "mm"
[parts.nozzle]
kind = "pipe"
size = "2"
length = 100.0
fixed = true
[parts.spool]
kind = "pipe"
size = "2"
length = { free = true, min = 50.0, max = 2000.0, start = 640.0 }
[parts.bend]
kind = "elbow"
size = "2"
angle = { free = true, min = 10.0, max = 170.0, start = 30.0 }
[parts.tail]
kind = "pipe"
size = "2"
length = 200.0
[[constraints]]
type = "mate"
a = "nozzle.outlet"
b = "spool.inlet"
twist = 0
[[constraints]]
type = "mate"
a = "spool.outlet"
b = "bend.inlet"
twist = 0
[[constraints]]
type = "mate"
a = "bend.outlet"
b = "tail.inlet"
twist = 0
"""
    spec, worst = placed(tmp_path, text)
    assert spec.placed == ["spool", "bend", "tail"] and worst < 1e-9
    # the tail's far end: 100 + 640 along z, then a 30 degree bend of the long radius
    tail = spec.world_from_part[spec.index["tail"]]
    np.testing.assert_allclose(
        tail[:3, 2], [np.sin(np.radians(30.0)), 0.0, np.cos(np.radians(30.0))], atol=1e-12
    )


def test_a_run_names_the_parts_no_walk_reaches(tmp_path):
    path = tmp_path / "spec.toml"
    text = CHAIN.replace(
        'a = "base.outlet"\nb = "elbow.inlet"', 'a = "spool.outlet"\nb = "elbow.inlet"'
    )
    path.write_text(
        text.format(
            pipe=mesh_path(tmp_path, "pipe_straight_250"), elbow=mesh_path(tmp_path, "elbow_90")
        )
    )
    status, out, err = assemble("run", path, "-o", tmp_path / "out")
    assert "placed by no mate from a posed part (left where they are): elbow" in out, out + err


def test_the_shipped_route_has_no_positions_and_starts_with_every_piece_placed():
    spec = load_spec(MESHES / "closure.toml")
    assert sorted(spec.placed) == ["bend_1", "bend_2", "spool_1", "spool_3", "travel"]
