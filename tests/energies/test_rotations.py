import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from energies.rotations import (
    direction_jacobian,
    exp,
    left_jacobian,
    log,
    matrix_from_pose,
    point_jacobian,
    pose_from_matrix,
    retract,
    skew,
)

seeds = st.integers(min_value=0, max_value=2**32 - 1)


@settings(max_examples=50, deadline=None)
@given(seed=seeds)
def test_skew_is_the_cross_product(seed):
    rng = np.random.default_rng(seed)
    v, w = rng.normal(size=(2, 5, 3))
    np.testing.assert_allclose(skew(v) @ w[..., None], np.cross(v, w)[..., None], atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(seed=seeds)
def test_exp_log_round_trip_near_identity_and_half_turn(seed):
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(4, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.array([1e-9, 0.3, 2.5, np.pi - 1e-6])[:, None]
    w = axes * angles
    r = exp(w)
    np.testing.assert_allclose(
        r @ np.swapaxes(r, 1, 2), np.broadcast_to(np.eye(3), r.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)
    np.testing.assert_allclose(exp(log(r)), r, atol=1e-9)


@settings(max_examples=50, deadline=None)
@given(seed=seeds)
def test_retract_zero_is_identity_and_small_steps_round_trip(seed):
    rng = np.random.default_rng(seed)
    r, t = exp(rng.normal(size=(3, 3)) * 2), rng.normal(size=(3, 3))
    r0, t0 = retract(r, t, np.zeros((3, 6)))
    np.testing.assert_array_equal(t0, t)
    np.testing.assert_allclose(r0, r, atol=1e-15)
    step = rng.normal(size=(3, 6)) * 1e-3
    r1, t1 = retract(*retract(r, t, step), -step)
    np.testing.assert_allclose(r1, r, atol=1e-12)
    np.testing.assert_allclose(t1, t, atol=1e-15)


@settings(max_examples=50, deadline=None)
@given(seed=seeds)
def test_point_and_direction_jacobians_follow_the_convention(seed):
    rng = np.random.default_rng(seed)
    r, t = exp(rng.normal(size=(1, 3)) * 2), rng.normal(size=(1, 3))
    p = rng.normal(size=3)
    eps = 1e-6
    jp = point_jacobian((r[0] @ p)[None])[0]
    jn = direction_jacobian((r[0] @ p)[None])[0]
    for j in range(6):
        step = np.zeros((1, 6))
        step[0, j] = eps
        (rp, tp), (rm, tm) = retract(r, t, step), retract(r, t, -step)
        np.testing.assert_allclose(
            (rp[0] @ p + tp[0] - rm[0] @ p - tm[0]) / (2 * eps), jp[:, j], atol=1e-8
        )
        np.testing.assert_allclose((rp[0] @ p - rm[0] @ p) / (2 * eps), jn[:, j], atol=1e-8)


def test_matrix_round_trip_and_refusals():
    r, t = exp(np.array([0.1, -2.0, 0.5])), np.array([1.0, 2.0, 3.0])
    r2, t2 = pose_from_matrix(matrix_from_pose(r, t))
    np.testing.assert_allclose(r2, r, atol=1e-12)
    np.testing.assert_array_equal(t2, t)
    for bad in (np.eye(3), np.diag([1.0, 1.0, -1.0, 1.0]), np.diag([2.0, 1.0, 1.0, 1.0])):
        try:
            pose_from_matrix(bad)
        except ValueError:
            continue
        raise AssertionError(f"accepted {bad}")


@settings(max_examples=50, deadline=None)
@given(seed=seeds, magnitude=st.sampled_from([1e-6, 1e-3, 0.5, 3.0]))
def test_left_jacobian_maps_chart_steps_to_world_increments(seed, magnitude):
    rng = np.random.default_rng(seed)
    w = rng.normal(size=3)
    w *= magnitude / np.linalg.norm(w)
    jac = left_jacobian(w)
    eps = 1e-6
    for j in range(3):
        e = np.zeros(3)
        e[j] = eps
        increment = log(exp(w + e) @ exp(w).T) - log(exp(w - e) @ exp(w).T)
        np.testing.assert_allclose(increment / (2 * eps), jac[:, j], atol=1e-8)
