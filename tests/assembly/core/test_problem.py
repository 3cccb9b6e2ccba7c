import numpy as np
import pytest
import trimesh

from assembly.core.part import Part, Port
from assembly.core.problem import Problem
from energies.contacts import SurfaceContact
from energies.rotations import exp, matrix_from_pose
from energies.surfaces import Plane, Sphere
from energies.terms import Mate, NoPenetration, PointOnSurface, PointToFixed


def pose(rng, scale=1.0):
    return matrix_from_pose(exp(rng.normal(size=3)), rng.normal(size=3) * scale)


@pytest.fixture
def problem():
    rng = np.random.default_rng(7)
    box = trimesh.creation.box(extents=(1.0, 1.0, 2.0))
    parts = [
        Part("base", box, fixed=True, world_from_part=pose(rng)),
        Part("elbow", box, world_from_part=pose(rng)),
        Part("ball", trimesh.creation.icosphere(2, radius=0.5), world_from_part=pose(rng)),
    ]
    parts[0].ports["out"] = Port.make([0, 0, 1], [0, 0, 1])
    parts[1].ports["in"] = Port.make([0, 0, -1], [0, 0, -1], up=[1, 0, 0])
    parts[1].surfaces["top"] = Plane([0, 0, 1], [0, 0, 1])
    parts[2].surfaces["ball"] = Sphere([0, 0, 0], 0.5)
    problem = Problem(parts)
    base, elbow = parts[0].ports["out"], parts[1].ports["in"]
    problem.add(Mate(base.origin, base.axis, elbow.origin, elbow.axis), ("base", "elbow"))
    problem.add(
        PointToFixed([[0.1, 0.2, 0.3], [0.0, 0.0, 0.5]], [1.0, 2.0, 3.0]),
        ("ball",),
        weight=[2.0, 0.5],
    )
    problem.add(
        SurfaceContact(parts[2].surfaces["ball"], parts[1].surfaces["top"]),
        ("ball", "elbow"),
        uv=[[[0.3, 0.2]], [[0.1, -0.2]]],
    )
    samples = parts[2].mesh.sample(20, seed=1)
    problem.add(PointOnSurface(samples, parts[1].implicit.implicit), ("ball", "elbow"), weight=0.3)
    problem.add(NoPenetration(samples, parts[0].implicit.implicit), ("ball", "base"))
    problem.add(PointToFixed([[0.0, 0.0, 0.0]], [0.0, 0.0, 0.0]), ("elbow",), hard=True)
    problem.add(
        Mate(elbow.origin, elbow.axis, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]), ("elbow", None), hard=True
    )
    return problem


def dense_numeric_jacobian(function, problem, state, eps=1e-6):
    columns = []
    for j in range(problem.size):
        step = np.zeros(problem.size)
        step[j] = eps
        plus, minus = (
            function(problem.retract(state, step)),
            function(problem.retract(state, -step)),
        )
        columns.append((plus - minus) / (2 * eps))
    return np.stack(columns, axis=1)


def test_unknowns_are_free_poses_and_surface_parameters(problem):
    assert problem.size == 2 * 6 + 2 * 2
    assert problem.column_names()[:6] == [
        f"elbow.{c}" for c in ("tx", "ty", "tz", "rx", "ry", "rz")
    ]
    state = problem.initial_state()
    moved = problem.retract(state, np.ones(problem.size))
    np.testing.assert_array_equal(moved.rotations[0], state.rotations[0])
    np.testing.assert_array_equal(moved.translations[0], state.translations[0])
    np.testing.assert_array_equal(moved.rotations[-1], np.eye(3))


def test_retract_by_zero_keeps_the_state(problem):
    state = problem.initial_state()
    same = problem.retract(state, np.zeros(problem.size))
    np.testing.assert_allclose(same.rotations, state.rotations, atol=1e-15)
    np.testing.assert_array_equal(same.translations, state.translations)
    np.testing.assert_array_equal(same.uv, state.uv)


def test_sparse_jacobian_matches_central_differences(problem):
    state = problem.initial_state()
    residual, jacobian = problem.evaluate(state)
    assert jacobian.shape == (residual.size, problem.size)
    numeric = dense_numeric_jacobian(problem.residual, problem, state)
    assert np.abs(jacobian.toarray() - numeric).max() / max(1.0, np.abs(numeric).max()) < 1e-6


def test_gradient_matches_central_differences_of_energy(problem):
    state = problem.initial_state()
    numeric = dense_numeric_jacobian(lambda s: np.array([problem.energy(s)]), problem, state)[0]
    np.testing.assert_allclose(problem.gradient(state), numeric, rtol=1e-6, atol=1e-7)


def test_hard_terms_are_constraints_not_energy(problem):
    state = problem.initial_state()
    soft_rows = 6 + 2 * 3 + 6 + 20 + 20
    assert problem.residual(state).size == soft_rows
    constraints = problem.constraints(state)
    assert constraints.equality.size == 3 + 6
    assert constraints.inequality.size == 0
    numeric = dense_numeric_jacobian(lambda s: problem.constraints(s).equality, problem, state)
    np.testing.assert_allclose(constraints.equality_jacobian.toarray(), numeric, atol=1e-7)


def test_weights_scale_the_energy(problem):
    state = problem.initial_state()
    binding = problem.bindings[1]
    residuals = problem.instance_residuals(state)[1]
    before = problem.energy(state)
    binding.sqrt_weight = binding.sqrt_weight * np.sqrt(3.0)
    expected = before + 2.0 * float(np.sum(np.array([2.0, 0.5]) * residuals**2))
    assert problem.energy(state) == pytest.approx(expected, rel=1e-12)


def test_no_penetration_counts_only_points_inside():
    box = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    parts = [Part("wall", box, fixed=True), Part("probe", box)]
    problem = Problem(parts)
    points = np.array([[0.0, 0.0, 0.5], [0.0, 0.0, 3.0]])
    problem.add(NoPenetration(points, parts[0].implicit.implicit), ("probe", "wall"))
    residual, jacobian = problem.evaluate(problem.initial_state())
    np.testing.assert_allclose(residual, [-0.5, 0.0])
    assert jacobian[1].nnz == 0 or np.all(jacobian[1].data == 0)


def test_unknown_parts_and_bad_weights_are_refused(problem):
    with pytest.raises(KeyError):
        problem.add(PointToFixed([[0, 0, 0]], [0, 0, 0]), ("nothing",))
    with pytest.raises(ValueError):
        problem.add(PointToFixed([[0, 0, 0]], [0, 0, 0]), ("ball",), weight=-1.0)
    with pytest.raises(ValueError):
        problem.add(PointToFixed([[0, 0, 0]], [0, 0, 0]), ("ball", "elbow"))
