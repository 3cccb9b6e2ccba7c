import numpy as np
import scipy.sparse as sp

from assembly.dynamics.obstacle_system import ObstacleSystem
from assembly.dynamics.particle import Layout, inequalities, linear_constraints
from assembly.dynamics.search import detour_starts
from tests.assembly.dynamics.flights import round_the_sphere


def test_the_condensed_newton_step_solves_the_full_kkt_system():
    problem = round_the_sphere(31)
    layout = Layout(problem.samples)
    a_eq, b_eq = linear_constraints(problem, layout)
    system = ObstacleSystem(layout, a_eq)
    x = detour_starts(problem)[0]
    _, jacobian, (samples, gradients) = inequalities(problem, layout, x)
    rng = np.random.default_rng(0)
    weights = rng.uniform(0.1, 10.0, size=samples.size)
    factor, blocks = system.factor(samples, gradients, weights)
    x_gradient = rng.normal(size=(problem.samples, 3))
    f_gradient = rng.normal(size=(problem.samples - 2, 3))
    residual = rng.normal(size=a_eq.shape[0])
    dx, dphi, y = system.solve(factor, blocks, x_gradient, f_gradient, residual)

    forces = np.zeros(layout.size, dtype=bool)
    forces[system.f_columns] = True
    hessian = sp.diags(np.where(forces, 2.0, 0.0)) + jacobian.T @ sp.diags(weights) @ jacobian
    gradient = np.zeros(layout.size)
    gradient[layout.x_columns(np.arange(problem.samples)).ravel()] = x_gradient.ravel()
    gradient[system.f_columns] = f_gradient.ravel()
    kkt = sp.bmat([[hessian, a_eq.T], [a_eq, None]]).toarray()
    exact = np.linalg.solve(kkt, np.concatenate([-gradient, -residual]))
    step = layout.join(dx, np.vstack([np.zeros((1, 3)), dphi, np.zeros((1, 3))]))
    np.testing.assert_allclose(step, exact[: layout.size], atol=1e-9 * np.abs(exact).max())
    np.testing.assert_allclose(y, -exact[layout.size :], atol=1e-9 * np.abs(exact).max())


def test_the_newton_matrix_is_banded_with_a_width_that_does_not_grow():
    widths = []
    for n in (101, 10001):
        layout = Layout(n)
        system = ObstacleSystem(layout, linear_constraints(round_the_sphere(n), layout)[0])
        widths.append((system.pattern.lower, system.pattern.upper))
    assert widths[0] == widths[1] and max(widths[0]) <= 10
