"""The real problems and solvers satisfy the protocols that the solvers are typed by."""

from assembly.core import examples
from assembly.solvers import SOLVERS, get_solver
from assembly.solvers.nlopt_adapter import NloptSolver
from assembly.solvers.problems import rosenbrock
from assembly.solvers.protocols import BoundedProblem, ConstrainedProblem, Problem, Solver


def test_an_assembly_is_a_problem_with_constraints_and_bounds():
    problem, _ = examples.chain(3)
    assert isinstance(problem, Problem)
    assert isinstance(problem, ConstrainedProblem)
    assert isinstance(problem, BoundedProblem)


def test_a_vector_problem_is_a_problem_without_constraints_or_bounds():
    problem = rosenbrock()
    assert isinstance(problem, Problem)
    assert not isinstance(problem, ConstrainedProblem)
    assert not isinstance(problem, BoundedProblem)
    assert not problem.has_hard


def test_every_registered_method_is_a_solver():
    for name, solver in SOLVERS.items():
        assert isinstance(solver, Solver), name
        assert solver.name == name and isinstance(solver.options, dict)


def test_nlopt_has_its_own_driver():
    solver = get_solver("nlopt:LD_LBFGS")
    assert isinstance(solver, NloptSolver) and not isinstance(solver, Solver)
