import numpy as np
import pytest

from energies.losses import LOSSES, robust_scale


@pytest.mark.parametrize("name", sorted(LOSSES))
def test_loss_slope_matches_central_differences_and_is_one_at_zero(name):
    loss = LOSSES[name]
    s = np.linspace(0.01, 9.0, 50)
    value, slope = loss(s, 1.3)
    eps = 1e-6
    numeric = (loss(s + eps, 1.3)[0] - loss(s - eps, 1.3)[0]) / (2 * eps)
    np.testing.assert_allclose(slope, numeric, rtol=1e-6, atol=1e-9)
    small_value, small_slope = loss(np.array([1e-12]), 1.3)
    np.testing.assert_allclose(small_slope, 1.0, atol=1e-9)
    np.testing.assert_allclose(small_value, 1e-12, rtol=1e-6)


def test_robust_losses_grow_slower_than_squares():
    s = np.array([100.0])
    assert (
        LOSSES["huber"](s, 1.0)[0] < 100.0
        and LOSSES["cauchy"](s, 1.0)[0] < LOSSES["huber"](s, 1.0)[0]
    )
    value, slope = LOSSES["truncated"](np.array([0.5, 100.0]), 1.0)
    np.testing.assert_array_equal(value, [0.5, 1.0])
    np.testing.assert_array_equal(slope, [1.0, 0.0])


def test_robust_scale_ignores_a_minority_of_outliers():
    rng = np.random.default_rng(0)
    residuals = np.concatenate([rng.normal(0.0, 0.5, 9000), rng.uniform(50, 100, 1000)])
    assert robust_scale(residuals, 1e-9) == pytest.approx(0.5 * 1.15, rel=0.1)
    assert robust_scale(np.zeros(10), 1e-3) == 1e-3
