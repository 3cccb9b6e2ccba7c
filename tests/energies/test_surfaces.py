import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from energies.surfaces import SURFACES, Cone, Cylinder, Plane, Sphere, Torus

EXAMPLES = {
    "plane": Plane([0.1, -0.2, 0.3], [0.2, 1.0, -0.4]),
    "cylinder": Cylinder([0.0, 0.5, 0.0], [1.0, 1.0, 0.0], 0.7),
    "sphere": Sphere([0.3, 0.0, -0.1], 1.3, axis=[0.0, 1.0, 1.0]),
    "torus": Torus([0.0, 0.0, 0.2], [0.0, 0.0, 1.0], 1.5, 0.4),
    "cone": Cone([0.0, 0.0, -1.0], [0.3, 0.0, 1.0], np.radians(25.0)),
}
seeds = st.integers(min_value=0, max_value=2**32 - 1)


def random_uv(rng, m=8):
    """Parameters away from the sphere's poles and the cone's apex."""
    return np.stack([rng.uniform(-3.0, 3.0, m), rng.uniform(0.2, 1.2, m)], axis=1)


def test_every_surface_has_an_example():
    assert set(EXAMPLES) == set(SURFACES)
    for name, surface in EXAMPLES.items():
        assert isinstance(surface, SURFACES[name])


@pytest.mark.parametrize("name", sorted(EXAMPLES))
@settings(max_examples=25, deadline=None)
@given(seed=seeds)
def test_uv_derivatives_match_central_differences(name, seed):
    surface = EXAMPLES[name]
    uv = random_uv(np.random.default_rng(seed))
    sample = surface.evaluate(uv)
    eps = 1e-6
    for j in range(2):
        step = np.zeros(2)
        step[j] = eps
        plus, minus = surface.evaluate(uv + step), surface.evaluate(uv - step)
        np.testing.assert_allclose(
            sample.point_uv[:, :, j], (plus.point - minus.point) / (2 * eps), atol=1e-8
        )
        np.testing.assert_allclose(
            sample.normal_uv[:, :, j], (plus.normal - minus.normal) / (2 * eps), atol=1e-8
        )


@pytest.mark.parametrize("name", sorted(EXAMPLES))
@settings(max_examples=25, deadline=None)
@given(seed=seeds)
def test_normal_is_unit_perpendicular_and_outward(name, seed):
    surface = EXAMPLES[name]
    uv = random_uv(np.random.default_rng(seed))
    sample = surface.evaluate(uv)
    np.testing.assert_allclose(np.linalg.norm(sample.normal, axis=1), 1.0, atol=1e-12)
    tangential = np.einsum("mi,mij->mj", sample.normal, sample.point_uv)
    np.testing.assert_allclose(tangential, 0.0, atol=1e-12)
    value, gradient = surface.implicit(sample.point)
    np.testing.assert_allclose(value, 0.0, atol=1e-12)
    np.testing.assert_allclose(gradient, sample.normal, atol=1e-9)
    outside, _ = surface.implicit(sample.point + 0.05 * sample.normal)
    inside, _ = surface.implicit(sample.point - 0.05 * sample.normal)
    np.testing.assert_allclose(outside, 0.05, atol=1e-9)
    np.testing.assert_allclose(inside, -0.05, atol=1e-9)


@pytest.mark.parametrize("name", sorted(EXAMPLES))
@settings(max_examples=25, deadline=None)
@given(seed=seeds)
def test_implicit_gradient_matches_central_differences(name, seed):
    surface = EXAMPLES[name]
    points = np.random.default_rng(seed).normal(size=(16, 3)) * 2.0
    _, gradient = surface.implicit(points)
    eps = 1e-6
    for j in range(3):
        step = np.zeros(3)
        step[j] = eps
        numeric = (surface.implicit(points + step)[0] - surface.implicit(points - step)[0]) / (
            2 * eps
        )
        np.testing.assert_allclose(gradient[:, j], numeric, atol=1e-6)


@pytest.mark.parametrize("name", sorted(EXAMPLES))
@settings(max_examples=25, deadline=None)
@given(seed=seeds)
def test_project_finds_the_closest_point(name, seed):
    rng = np.random.default_rng(seed)
    surface = EXAMPLES[name]
    sample = surface.evaluate(random_uv(rng))
    lifted = sample.point + rng.uniform(-0.1, 0.3, size=(8, 1)) * sample.normal
    back = surface.evaluate(surface.project(lifted))
    np.testing.assert_allclose(back.point, sample.point, atol=1e-9)


def test_analytic_distances_of_known_points():
    np.testing.assert_allclose(Sphere([0, 0, 0], 1.0).implicit([[0, 0, 3.0]])[0], [2.0])
    np.testing.assert_allclose(
        Cylinder([0, 0, 0], [0, 0, 1], 1.0).implicit([[0, 0.5, 9.0]])[0], [-0.5]
    )
    np.testing.assert_allclose(
        Torus([0, 0, 0], [0, 0, 1], 2.0, 0.5).implicit([[2.0, 0, 1.0]])[0], [0.5]
    )
    np.testing.assert_allclose(Plane([0, 0, 1], [0, 0, 2]).implicit([[5.0, 1, 0]])[0], [-1.0])
    cone = Cone([0, 0, 0], [0, 0, 1], np.radians(45.0))
    np.testing.assert_allclose(cone.implicit([[0, 0, -2.0], [0, 0, 1.0]])[0], [2.0, -np.sqrt(0.5)])


@pytest.mark.parametrize(
    "make",
    [
        lambda: Plane([0, 0, 0], [0, 0, 0]),
        lambda: Cylinder([0, 0, 0], [0, 0, 1], -1.0),
        lambda: Sphere([0, 0, 0], 0.0),
        lambda: Torus([0, 0, 0], [0, 0, 1], 1.0, 2.0),
        lambda: Cone([0, 0, 0], [0, 0, 1], np.radians(95.0)),
        lambda: Cylinder([0, 0, 0], [np.nan, 0, 1], 1.0),
    ],
)
def test_degenerate_surfaces_are_refused(make):
    with pytest.raises(ValueError):
        make()
