import numpy as np
import pytest
import trimesh

from assembly import examples
from assembly.part import Part, Port
from assembly.problem import Problem
from assembly.solvers import SOLVERS, Termination, solve
from assembly.solvers.problems import rosenbrock
from energies.rotations import exp, matrix_from_pose
from energies.terms import AxisParallel, Mate, PointToFixed

METHODS = [*SOLVERS, "nlopt:LD_LBFGS", "nlopt:LD_SLSQP"]


def mate_residual(problem, result):
    return max(r.max() for r in result.residuals)


@pytest.mark.parametrize("method", METHODS)
def test_every_method_closes_the_rectangular_loop(method):
    problem, _ = examples.rectangular_loop(seed=3)
    first_order = method == "sd"
    result = solve(problem, method, tolerance=1e-9 if first_order else 1e-13, max_iterations=3000)
    assert result.termination is Termination.CONVERGED, result.brief_report()
    assert result.energy < (1e-8 if first_order else 1e-12)
    assert result.initial_energy > 0.1
    assert result.method == method and result.status == "converged"
    assert result.iterations == len(result.history) - 1
    assert result.evaluations >= result.iterations
    assert result.seconds > 0
    assert set(result.poses) == {p.name for p in problem.parts}
    assert mate_residual(problem, result) < (1e-4 if first_order else 1e-6)
    np.testing.assert_array_equal(result.poses["pipe0"], problem.parts[0].world_from_part)


@pytest.mark.parametrize("method", ["newton", "cg", "sqp"])
def test_free_spin_loop_converges_despite_its_singular_solution(method):
    problem, _ = examples.rectangular_loop(seed=1, twist=False)
    result = solve(problem, method, tolerance=1e-12, max_iterations=3000)
    assert result.termination is Termination.CONVERGED, result.brief_report()


@pytest.mark.parametrize("method", METHODS)
def test_runs_are_deterministic(method):
    results = [
        solve(examples.rectangular_loop(seed=2)[0], method, max_iterations=300) for _ in range(2)
    ]
    assert results[0].iterations == results[1].iterations
    assert results[0].evaluations == results[1].evaluations
    assert results[0].energy == results[1].energy


@pytest.mark.parametrize("method", ["sqp", "nlopt:LD_SLSQP"])
def test_hard_mates_are_satisfied_exactly(method):
    problem, _ = examples.rectangular_loop(seed=4)
    problem.bindings[0].hard = True
    result = solve(problem, method, constraint_tolerance=1e-11)
    assert result.violation < 1e-9, result.brief_report()
    assert result.termination is Termination.CONVERGED


@pytest.mark.parametrize("method", ["sd", "cg", "newton", "nlopt:LD_LBFGS"])
def test_methods_without_hard_constraints_refuse_them(method):
    problem, _ = examples.rectangular_loop()
    problem.bindings[0].hard = True
    with pytest.raises(ValueError, match="cannot take hard"):
        solve(problem, method)


def test_unknown_methods_and_options_are_refused_with_a_suggestion():
    with pytest.raises(ValueError, match="did you mean 'newton'"):
        solve(rosenbrock(), "newtn")
    with pytest.raises(ValueError, match="did you mean nlopt:LD_SLSQP"):
        solve(rosenbrock(), "nlopt:LD_SLSQPP")
    with pytest.raises(ValueError, match="unknown option"):
        solve(rosenbrock(), "newton", tolerence=1e-3)


def test_newton_reaches_the_rosenbrock_minimum_to_1e_10():
    result = solve(rosenbrock(), "newton", tolerance=1e-30)
    assert np.abs(result.state - 1.0).max() < 1e-10


# Pinned on one small problem so that a silent change of algorithm shows.
PINNED = {
    "sd": (109, 120),
    "cg": (31, 48),
    "newton": (18, 28),
    "sqp": (10, 33),
    "nlopt:LD_LBFGS": (38, 54),
    "nlopt:LD_SLSQP": (34, 48),
}


@pytest.mark.parametrize("method", sorted(PINNED))
def test_rosenbrock_iterations_and_evaluations_are_pinned(method):
    result = solve(rosenbrock(), method, max_iterations=5000)
    assert result.termination is Termination.CONVERGED
    assert (result.iterations, result.evaluations) == PINNED[method]
    assert result.poses is None


def test_fletcher_reeves_is_an_option():
    result = solve(rosenbrock(), "cg", beta="fr", max_iterations=5000)
    assert result.termination is Termination.CONVERGED
    assert result.iterations != PINNED["cg"][0]


@pytest.mark.parametrize("method", ["sd", "cg", "newton", "sqp", "nlopt:LD_LBFGS"])
def test_callback_sees_every_iterate_and_can_stop(method):
    seen = []

    def callback(record):
        seen.append(record.energy)
        return len(seen) == 3

    result = solve(rosenbrock(), method, callback=callback)
    assert result.termination is Termination.STOPPED
    assert len(seen) == 3
    assert result.history[-1].energy == seen[-1]


def pipe_pair():
    pipe = trimesh.creation.cylinder(radius=0.1, height=1.0)
    a = Part("a", pipe, fixed=True, ports={"out": Port.make([0, 0, 0.5], [0, 0, 1])})
    b = Part("b", pipe, ports={"in": Port.make([0, 0, -0.5], [0, 0, -1])})
    return a, b


def test_a_mate_started_half_a_turn_off_is_left_and_solved():
    a, b = pipe_pair()
    b.world_from_part = matrix_from_pose(exp([np.pi, 0.0, 0.0]), [0.0, 0.0, 0.0])
    problem = Problem([a, b])
    pa, pb = a.ports["out"], b.ports["in"]
    problem.add(Mate(pa.origin, pa.axis, pb.origin, pb.axis), ("a", "b"))
    assert problem.energy(problem.initial_state()) == pytest.approx(4.0)
    assert np.abs(problem.gradient(problem.initial_state())).max() < 1e-12
    result = solve(problem, "newton")
    assert result.termination is Termination.CONVERGED
    assert "stationary start" in result.message


def test_a_parallel_constraint_started_perpendicular_is_left_and_solved():
    a, b = pipe_pair()
    b.world_from_part = matrix_from_pose(exp([np.pi / 2, 0.0, 0.0]), [2.0, 0.0, 0.0])
    problem = Problem([a, b])
    problem.add(AxisParallel([0, 0, 1], [0, 0, 1]), ("a", "b"))
    result = solve(problem, "newton")
    assert result.termination is Termination.CONVERGED, result.brief_report()


def test_incompatible_targets_end_as_conflicting():
    a, b = pipe_pair()
    problem = Problem([a, b])
    problem.add(PointToFixed([[0, 0, 0]], [0, 0, 0]), ("b",))
    problem.add(PointToFixed([[0, 0, 0]], [1, 0, 0]), ("b",))
    result = solve(problem, "newton")
    assert result.status == "conflicting"
    assert result.energy == pytest.approx(0.5, rel=1e-9)


def test_adaptive_damping_converges_fast_on_a_long_chain():
    problem, solution = examples.chain(100, twist=True, seed=5)
    result = solve(problem, "newton", tolerance=1e-16)
    assert result.termination is Termination.CONVERGED
    assert result.iterations <= 10
    assert max(np.abs(result.poses[k] - solution[k]).max() for k in solution) < 1e-6


def test_newton_by_conjugate_gradients_reaches_the_direct_solution():
    problem, _ = examples.chain(30)
    direct = solve(problem, "newton", tolerance=1e-20)
    iterative = solve(problem, "newton", tolerance=1e-20, linear_solver="cg")
    assert iterative.termination is Termination.CONVERGED
    for name, pose in direct.poses.items():
        np.testing.assert_allclose(iterative.poses[name][:3, 3], pose[:3, 3], atol=1e-6)
