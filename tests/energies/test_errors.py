"""What each term misses by, in length units and radians, on configurations whose misses
are known by construction."""

import numpy as np
import pytest

from energies.contacts import FaceOnPlane, SurfaceContact
from energies.rotations import exp
from energies.surfaces import Plane, Sphere
from energies.terms import (
    AxisParallel,
    Distance,
    Mate,
    NoPenetration,
    PointOnSurface,
    PointToFixed,
    PointToPoint,
    Slope,
)

IDENTITY = (np.eye(3)[None], np.zeros((1, 3)))


def pose(rotation_vector=(0.0, 0.0, 0.0), translation=(0.0, 0.0, 0.0)):
    return exp(np.asarray(rotation_vector, dtype=float))[None], np.asarray([translation], float)


def errors(term, poses, uv=()):
    return term.errors(term.values(poses, uv))


def test_points_miss_by_their_distance():
    found = errors(PointToFixed([[1.0, 0.0, 0.0]], [[4.0, 4.0, 0.0]]), [IDENTITY])
    assert found.position == pytest.approx([5.0]) and found.angle is None
    found = errors(
        PointToPoint([[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]]),
        [IDENTITY, pose((0.0, 0.0, 0.0), (0, 3, 4))],
    )
    assert found.position == pytest.approx([5.0])


@pytest.mark.parametrize("tilt", [0.5, 3.0, 40.0])
def test_a_mate_misses_by_its_gap_and_the_turn_of_its_axes(tilt):
    # b's inlet faces -z at b's origin; b sits 2 along y and tilted about x
    term = Mate([[0.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]], [[0.0, 0.0, 0.0]], [[0.0, 0.0, -1.0]])
    found = errors(term, [IDENTITY, pose((np.radians(tilt), 0.0, 0.0), (0.0, 2.0, 0.0))])
    assert found.position == pytest.approx([2.0])
    np.testing.assert_allclose(found.offset, [[0.0, -2.0, 0.0]])  # from b's origin to a's
    assert np.degrees(found.angle) == pytest.approx([tilt])


def test_a_mate_with_a_twist_misses_by_the_turn_of_its_ups():
    term = Mate(
        [[0.0, 0.0, 0.0]],
        [[0.0, 0.0, 1.0]],
        [[0.0, 0.0, 0.0]],
        [[0.0, 0.0, -1.0]],
        ups_a=[[1.0, 0.0, 0.0]],
        ups_b=[[1.0, 0.0, 0.0]],
        twists=[0.0],
    )
    found = errors(term, [IDENTITY, pose((0.0, 0.0, np.radians(7.0)))])
    assert found.position == pytest.approx([0.0], abs=1e-12)
    assert np.degrees(found.angle) == pytest.approx([7.0])


def test_a_mate_with_a_gap_misses_by_the_distance_from_the_gap():
    term = Mate(
        [[0.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]], [[0.0, 0.0, 0.0]], [[0.0, 0.0, -1.0]], gaps=3.0
    )
    found = errors(term, [IDENTITY, pose((0.0, 0.0, 0.0), (0.0, 0.0, 5.0))])
    assert found.position == pytest.approx([2.0])


@pytest.mark.parametrize("between", [10.0, 170.0])
def test_parallel_axes_miss_by_the_angle_between_them_either_sense(between):
    term = AxisParallel([[0.0, 0.0, 1.0]], [[0.0, 0.0, 1.0]])
    found = errors(term, [IDENTITY, pose((np.radians(between), 0.0, 0.0))])
    assert np.degrees(found.angle) == pytest.approx([10.0]) and found.position is None


def test_a_slope_misses_by_the_angle_off_its_fall():
    grade = 0.01
    term = Slope([[1.0, 0.0, 0.0]], [grade])
    # the x axis turned down by the grade's angle and 2 degrees more
    fall = np.arctan(grade) + np.radians(2.0)
    found = errors(term, [pose((0.0, fall, 0.0))])
    assert np.degrees(found.angle) == pytest.approx([2.0])


def test_a_distance_misses_by_how_far_it_is_off():
    term = Distance([[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]], [10.0])
    found = errors(term, [IDENTITY, pose((0.0, 0.0, 0.0), (0.0, 0.0, 11.5))])
    assert found.position == pytest.approx([1.5])


def test_a_point_misses_a_surface_by_its_distance_and_a_clear_one_misses_nothing():
    plane = Plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    points = [[0.0, 0.0, 0.7], [0.0, 0.0, -0.3]]
    assert errors(
        PointOnSurface(points, plane.implicit), [IDENTITY, IDENTITY]
    ).position == pytest.approx([0.7, 0.3])
    assert errors(
        NoPenetration(points, plane.implicit), [IDENTITY, IDENTITY]
    ).position == pytest.approx([0.0, 0.3])


@pytest.mark.parametrize("weight", [1.0, 4.0])
def test_a_contact_misses_by_its_gap_and_the_turn_of_its_normals(weight):
    ball = Sphere([0.0, 0.0, 0.0], 1.0)
    floor = Plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    term = SurfaceContact(ball, floor, normal_weight=weight)
    # the ball's point with normal -z and the floor's origin: the ball 0.2 above, the
    # floor tilted 5 degrees
    uv_ball = np.array([[0.0, -np.pi / 2]])  # the south pole
    uv_floor = np.array([[0.0, 0.0]])
    found = errors(
        term,
        [pose((0.0, 0.0, 0.0), (0.0, 0.0, 1.2)), pose((np.radians(5.0), 0.0, 0.0))],
        [uv_ball, uv_floor],
    )
    assert found.position == pytest.approx([0.2], abs=1e-9)
    assert np.degrees(found.angle) == pytest.approx([5.0])


def test_a_seated_face_misses_by_its_highest_sample_and_its_tilt():
    plane = Plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    samples = np.array([[[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])
    term = FaceOnPlane(plane, samples, [[0.0, 0.0, -1.0]], normal_weight=2.0)
    tilt = np.radians(3.0)
    found = errors(term, [IDENTITY, pose((0.0, tilt, 0.0), (0.0, 0.0, 0.5))])
    assert found.position == pytest.approx([0.5 + np.sin(tilt)])
    assert np.degrees(found.angle) == pytest.approx([3.0])
