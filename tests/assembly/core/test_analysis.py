import numpy as np
import pytest
import trimesh

from assembly.core import examples
from assembly.core.analysis import diagnose
from assembly.core.part import Part, Port
from assembly.core.problem import Problem
from assembly.solvers import solve
from energies.rotations import exp, matrix_from_pose
from energies.terms import Mate, PointToFixed, PointToPoint


def pair(pose_b=None):
    pipe = trimesh.creation.cylinder(radius=0.1, height=1.0)
    a = Part("a", pipe, fixed=True, ports={"out": Port.make([0, 0, 0.5], [0, 0, 1])})
    b = Part(
        "b",
        pipe,
        ports={"in": Port.make([0, 0, -0.5], [0, 0, -1])},
        world_from_part=pose_b if pose_b is not None else np.eye(4),
    )
    return a, b


def mate(problem, a, b):
    pa, pb = a.ports["out"], b.ports["in"]
    problem.add(Mate(pa.origin, pa.axis, pb.origin, pb.axis), ("a", "b"), label="mate")


def test_a_single_mate_leaves_the_spin_about_the_port_axis():
    a, b = pair(matrix_from_pose(exp([0.1, -0.2, 0.3]), [0.3, 0.1, 0.9]))
    problem = Problem([a, b])
    mate(problem, a, b)
    result = solve(problem, "newton", tolerance=1e-20)
    diagnosis = diagnose(problem, result.state)
    assert diagnosis.dof == 1
    (freedom,) = diagnosis.parts
    assert freedom.count == 1 and not freedom.translations
    (spin,) = freedom.rotations
    np.testing.assert_allclose(abs(spin.axis @ [0, 0, 1]), 1.0, atol=1e-9)
    np.testing.assert_allclose(spin.point[:2], [0.0, 0.0], atol=1e-9)
    assert "1 rotation" in freedom.describe()


def test_a_point_to_point_leaves_three_rotations_about_the_point():
    a, b = pair(matrix_from_pose(exp([0.4, 0.0, 0.1]), [1.0, 2.0, 3.0]))
    problem = Problem([a, b])
    problem.add(PointToPoint([0, 0, 0.5], [0, 0, -0.5]), ("a", "b"))
    result = solve(problem, "newton", tolerance=1e-20)
    diagnosis = diagnose(problem, result.state)
    assert diagnosis.dof == 3
    assert len(diagnosis.parts[0].rotations) == 3
    for rotation in diagnosis.parts[0].rotations:
        np.testing.assert_allclose(
            np.cross(rotation.point - [0, 0, 0.5], rotation.axis), 0, atol=1e-8
        )


def test_a_fixed_and_mated_chain_reports_each_spin():
    problem, _ = examples.chain(4)
    result = solve(problem, "newton", tolerance=1e-20)
    diagnosis = diagnose(problem, result.state)
    assert diagnosis.dof == 3
    assert [p.part for p in diagnosis.parts] == ["pipe1", "pipe2", "pipe3"]
    for freedom in diagnosis.parts:
        assert freedom.count == 1 and len(freedom.rotations) == 1
        np.testing.assert_allclose(abs(freedom.rotations[0].axis[2]), 1.0, atol=1e-8)
    assert not diagnosis.redundant and not diagnosis.conflicting


def test_a_duplicated_constraint_is_redundant():
    a, b = pair(matrix_from_pose(exp([0.1, 0.0, 0.0]), [0.0, 0.2, 1.0]))
    problem = Problem([a, b])
    mate(problem, a, b)
    mate(problem, a, b)
    result = solve(problem, "newton", tolerance=1e-20)
    diagnosis = diagnose(problem, result.state)
    assert [(f.binding, f.instance) for f in diagnosis.redundant] == [(1, 0)]
    assert diagnosis.dof == 1


def test_the_mate_that_closes_a_rigid_loop_is_redundant():
    problem, _ = examples.rectangular_loop()
    result = solve(problem, "newton", tolerance=1e-20)
    diagnosis = diagnose(problem, result.state)
    assert diagnosis.dof == 0
    assert [(f.label, f.instance) for f in diagnosis.redundant] == [("mate", 7)]


def test_incompatible_point_targets_are_both_conflicting():
    a, b = pair()
    problem = Problem([a, b])
    problem.add(PointToFixed([[0, 0, 0]], [0, 0, 0]), ("b",), label="near")
    problem.add(PointToFixed([[0, 0, 0]], [1, 0, 0]), ("b",), label="far")
    result = solve(problem, "newton")
    diagnosis = diagnose(problem, result.state)
    assert {f.label for f in diagnosis.conflicting} == {"near", "far"}
    assert all(f.residual == pytest.approx(0.5) for f in diagnosis.conflicting)
    assert "conflicting" in diagnosis.describe()


def test_a_long_free_spin_chain_has_exactly_its_spins_free_at_the_start():
    problem, _ = examples.chain(3000)
    diagnosis = diagnose(problem, problem.initial_state())
    assert diagnosis.dof == 2999
    counts = diagnosis.freedoms.counts
    assert counts.tolist() == [1] * 2999
    assert (diagnosis.freedoms.rotation_count == 1).all()
    assert not diagnosis.redundant and diagnosis.redundancy_complete


def test_a_long_rigid_chain_is_rigid_though_its_far_end_is_soft():
    problem, _ = examples.chain(2000, twist=True)
    diagnosis = diagnose(problem, problem.initial_state())
    assert diagnosis.dof == 0
    assert not diagnosis.redundant


def test_the_mate_that_closes_a_long_ring_is_redundant():
    problem, _ = examples.ring(400)
    result = solve(problem, "newton")
    diagnosis = diagnose(problem, result.state)
    assert diagnosis.dof == 0
    assert [(f.label, f.instance) for f in diagnosis.redundant] == [("mate", 399)]


@pytest.mark.parametrize(
    "build",
    [examples.rectangular_loop, lambda: examples.chain(60), lambda: examples.ring(12)],
    ids=["loop", "chain", "ring"],
)
def test_the_count_agrees_with_a_dense_svd(build):
    from assembly.core.analysis import _scaled_rows

    problem, _ = build()
    result = solve(problem, "newton", tolerance=1e-24)
    jacobian, _, _ = _scaled_rows(problem, result.state)
    singular = np.linalg.svd(jacobian.toarray(), compute_uv=False)
    dense = problem.size - int(np.sum(singular > 1e-8 * singular.max()))
    assert diagnose(problem, result.state, dense_limit=0).dof == dense


def test_the_sparse_and_the_dense_analysis_find_the_same_freedoms_and_redundancy():
    problem, _ = examples.ring(40)
    result = solve(problem, "newton")
    sparse = diagnose(problem, result.state, dense_limit=0)
    dense = diagnose(problem, result.state)
    assert sparse.dof == dense.dof == 0
    assert [(f.binding, f.instance) for f in sparse.redundant] == [(0, 39)]
    assert [(f.binding, f.instance) for f in dense.redundant] == [(0, 39)]
    problem, _ = examples.chain(80)
    sparse = diagnose(problem, problem.initial_state(), dense_limit=0)
    dense = diagnose(problem, problem.initial_state())
    assert sparse.dof == dense.dof == 79
    np.testing.assert_array_equal(sparse.freedoms.counts, dense.freedoms.counts)
