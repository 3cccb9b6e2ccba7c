"""Parameters as unknowns: end frames, their exact derivatives, bounds and rounding."""

import numpy as np
import pytest

from assembly.core.parameters import Parameter
from assembly.core.part import Part
from assembly.core.problem import Problem
from assembly.piping.generated import END_PORT, make, shape_of
from energies.rotations import exp
from energies.surfaces import Plane
from energies.terms import (
    AxisParallel,
    Distance,
    Mate,
    PointOnSurface,
    PointToFixed,
    PointToPoint,
    Slope,
)


def shaped_part(name, kind, rng, fixed=False, **dimensions):
    """A part of a kind with its length or angle free, at a random pose."""
    made = make(kind, "2", **dimensions)
    if kind == "pipe":
        parameter = Parameter("length", dimensions["length"], "mm", True, 10.0, 5000.0)
    else:
        angle = np.radians(dimensions["angle"])
        parameter = Parameter("angle", angle, "deg", True, np.radians(1.0), np.radians(179.0))
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = exp(rng.normal(size=3)), 100.0 * rng.normal(size=3)
    return Part(
        name,
        made.mesh,
        pose,
        fixed,
        dict(made.ports),
        {},
        dict(made.surfaces),
        made.parameters,
        shape_of(made, [parameter]),
    )


def rigid_part(name, rng):
    made = make("pipe", "2", length=200.0)
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = exp(rng.normal(size=3)), 100.0 * rng.normal(size=3)
    return Part(name, made.mesh, pose, False, dict(made.ports), {}, dict(made.surfaces))


def problem_with_every_term(seed, fixed_pipe=False):
    rng = np.random.default_rng(seed)
    parts = [
        shaped_part("pipe", "pipe", rng, fixed=fixed_pipe, length=400.0),
        shaped_part("elbow", "elbow", rng, angle=60.0),
        rigid_part("other", rng),
    ]
    problem = Problem(parts)
    pipe_end, elbow_end = problem.end_frame[0], problem.end_frame[1]
    port = END_PORT
    inlet = parts[1].ports["inlet"]
    problem.add(
        Mate(port.origin, port.axis, inlet.origin, inlet.axis, port.up, inlet.up, 0.3, 3.0),
        (pipe_end, "elbow"),
    )
    problem.add(Mate(port.origin, port.axis, inlet.origin, inlet.axis), (elbow_end, "other"))
    problem.add(PointToPoint(port.origin, [1.0, 2.0, 3.0]), (elbow_end, pipe_end))
    problem.add(PointToFixed(port.origin, [5.0, 6.0, 7.0]), (pipe_end,))
    problem.add(Distance(port.origin, [0.0, 0.0, 10.0], 250.0), (elbow_end, "pipe"))
    problem.add(Slope(port.axis, 0.02), (elbow_end,))
    problem.add(AxisParallel(port.axis, port.axis), (pipe_end, elbow_end))
    plane = Plane([0.0, 0.0, 30.0], [0.3, 0.1, 1.0])
    problem.add(PointOnSurface(port.origin, plane.implicit), (elbow_end, "other"))
    # several instances, some on end frames and some on parts' own frames
    sides = np.array([pipe_end, 1, elbow_end, 2])
    problem.add(
        PointToPoint(np.tile(port.origin, (4, 1)), [0.0, 1.0, 2.0]),
        (sides, np.array([problem.world, elbow_end, 0, pipe_end])),
    )
    return problem


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("fixed_pipe", [False, True])
def test_parameter_and_pose_derivatives_match_central_differences(seed, fixed_pipe):
    problem = problem_with_every_term(seed, fixed_pipe)
    rng = np.random.default_rng(seed + 10)
    state = problem.retract(problem.initial_state(), 0.05 * rng.normal(size=problem.size))
    residual, jacobian = problem.evaluate(state)
    assert problem.size == 6 * (2 if fixed_pipe else 3) + 2  # a length and an angle
    scale = problem.variable_scale()
    numeric = np.zeros(jacobian.shape)
    for j in range(problem.size):
        h = 1e-6 * scale[j]
        step = np.zeros(problem.size)
        step[j] = h
        plus = problem.residual(problem.retract(state, step))
        minus = problem.residual(problem.retract(state, -step))
        numeric[:, j] = (plus - minus) / (2 * h)
    dense = jacobian.toarray()
    parameters = slice(problem.parameter_offset, problem.size)
    assert np.abs(dense[:, parameters]).max() > 1e-3  # the parameters are seen
    np.testing.assert_allclose(dense, numeric, rtol=1e-5, atol=1e-6 * np.abs(dense).max())


def test_end_frames_carry_the_outlet_of_the_contract_at_any_value():
    rng = np.random.default_rng(3)
    parts = [
        shaped_part("pipe", "pipe", rng, length=321.0),
        shaped_part("elbow", "elbow", rng, angle=33.0),
    ]
    problem = Problem(parts)
    state = problem.initial_state()
    rotations, translations = problem.frames(state)[:2]
    for i, part in enumerate(parts):
        frame = problem.end_frame[i]
        outlet = part.ports["outlet"]
        pose = part.world_from_part
        np.testing.assert_allclose(
            translations[frame], pose[:3, :3] @ outlet.origin + pose[:3, 3], atol=1e-9
        )
        np.testing.assert_allclose(rotations[frame] @ END_PORT.axis, pose[:3, :3] @ outlet.axis)
        np.testing.assert_allclose(rotations[frame] @ END_PORT.up, pose[:3, :3] @ outlet.up)


def test_the_retraction_keeps_parameters_within_their_bounds_and_the_gradient_respects_them():
    rng = np.random.default_rng(4)
    problem = Problem([shaped_part("pipe", "pipe", rng, fixed=True, length=400.0)])
    problem.add(PointToFixed(END_PORT.origin, [0.0, 0.0, 0.0]), (problem.end_frame[0],))
    state = problem.retract(problem.initial_state(), np.array([-1e6]))
    assert state.parameters[0] == 10.0  # the lower bound
    assert problem.active_bounds(state) == [(0, "min")]
    gradient = np.array([1.0])  # descent would shorten it further
    assert problem.project_gradient(state, gradient)[0] == 0.0
    assert problem.project_gradient(state, -gradient)[0] == -1.0
    bounds = problem.bound_constraints(state)
    np.testing.assert_allclose(bounds.inequality, [0.0, 4990.0])
    np.testing.assert_allclose(bounds.inequality_jacobian.toarray(), [[1.0], [-1.0]])


def test_rounding_takes_the_nearest_step_inside_the_bounds():
    length = Parameter("length", 0.0, "mm", True, 50.0, 60.2, 1.0)
    assert length.rounded(55.4) == 55.0
    assert length.rounded(55.6) == 56.0
    assert length.rounded(60.15) == 60.0  # 61 lies above the bound
    assert length.rounded(50.2) == 50.0
    with pytest.raises(ValueError, match="no multiple"):
        Parameter("length", 0.0, "mm", True, 50.3, 50.7, 1.0).rounded(50.5)
    angle = Parameter("angle", 0.0, "deg", True, np.radians(1), np.radians(179), np.radians(1))
    assert angle.shown(angle.rounded(np.radians(44.6))) == pytest.approx(45.0)


def test_a_value_an_ulp_off_its_bound_is_on_it():
    rng = np.random.default_rng(5)
    part = shaped_part("elbow", "elbow", rng, fixed=True, angle=60.0)
    problem = Problem([part])
    lower = problem.lower[0]
    state = problem.initial_state()
    moved = problem.retract(state, np.array([lower - state.parameters[0]]))
    assert moved.parameters[0] == lower and problem.active_bounds(moved) == [(0, "min")]
