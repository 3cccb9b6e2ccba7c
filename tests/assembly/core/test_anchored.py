"""A problem whose free parameters are pulled toward their starts: its rows, its
Jacobian against central differences, and the field fits it leaves free."""

from dataclasses import replace

import numpy as np
import pytest

from assembly.core.anchored import Anchored
from assembly.core.problem import Problem
from tests.assembly.core.test_parameters import problem_with_every_term, shaped_part


@pytest.mark.parametrize("seed", [0, 1])
def test_the_pulled_jacobian_matches_central_differences(seed):
    problem = Anchored(problem_with_every_term(seed), weight=3.0)
    rng = np.random.default_rng(seed + 20)
    state = problem.retract(problem.initial_state(), 0.05 * rng.normal(size=problem.size))
    residual, jacobian = problem.evaluate(state)
    scale = problem.variable_scale()
    numeric = np.zeros(jacobian.shape)
    for j in range(problem.size):
        step = np.zeros(problem.size)
        step[j] = 1e-6 * scale[j]
        plus = problem.residual(problem.retract(state, step))
        minus = problem.residual(problem.retract(state, -step))
        numeric[:, j] = (plus - minus) / (2 * step[j])
    dense = jacobian.toarray()
    np.testing.assert_allclose(dense, numeric, rtol=1e-5, atol=1e-6 * np.abs(dense).max())
    assert problem.energy(state) == pytest.approx(residual @ residual)
    np.testing.assert_allclose(problem.gradient(state), 2.0 * dense.T @ residual)


def test_a_parameter_is_pulled_by_the_weight_over_its_range():
    inner = problem_with_every_term(0)
    problem = Anchored(inner, weight=2.0)
    start = inner.initial_state()
    assert problem.residual(start)[-2:] == pytest.approx([0.0, 0.0])
    moved = start.parameters.copy()
    k = int(np.flatnonzero(inner.parameter_free)[0])
    moved[k] += 0.5 * (inner.upper[k] - inner.lower[k])  # half its range
    pulled = problem.residual(replace(start, parameters=moved))
    assert pulled.size == inner.residual(start).size + 2
    assert pulled[-2] == pytest.approx(1.0)  # the weight times half


def test_a_field_fit_is_not_pulled():
    rng = np.random.default_rng(3)
    part = shaped_part("closure", "pipe", rng, length=400.0)
    part = replace(part, shape=replace(part.shape, field_fit=True))
    inner = Problem([part, shaped_part("spool", "pipe", rng, length=300.0)])
    problem = Anchored(inner, weight=1.0)
    assert (
        problem.residual(inner.initial_state()).size
        == inner.residual(inner.initial_state()).size + 1
    )
