import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from energies.registry import ENERGIES
from energies.rotations import exp, retract
from tests.energies.cases import CASES

BUILDERS = [(name, builder) for name, builders in CASES.items() for builder in builders]
IDS = [builder.__name__ for _, builder in BUILDERS]
seeds = st.integers(min_value=0, max_value=2**32 - 1)


def test_every_energy_has_cases():
    assert set(CASES) == set(ENERGIES)
    for name, builders in CASES.items():
        for builder in builders:
            term, _, _ = builder(np.random.default_rng(0))
            assert isinstance(term, ENERGIES[name].term)


def energy(term, poses, uv):
    values = term.evaluate(poses, uv).values
    if term.inequality:
        values = np.minimum(values, 0.0)
    return float(np.sum(values**2))


def perturbed(rng, poses, uv, angle, length):
    new_poses = [
        retract(
            r,
            t,
            np.concatenate(
                [rng.normal(size=t.shape) * length, rng.normal(size=t.shape) * angle], axis=1
            ),
        )
        for r, t in poses
    ]
    return new_poses, [x + rng.normal(size=x.shape) * angle for x in uv]


def variables(poses, uv):
    """Shapes of the increments: one (m, 6) per pose side, one (m, 2) per uv side."""
    return [t.shape[:1] + (6,) for _, t in poses] + [x.shape for x in uv]


def apply(poses, uv, steps):
    """Retract poses and shift uv by increments listed as ``variables`` orders them."""
    k = len(poses)
    new_poses = [retract(r, t, d) for (r, t), d in zip(poses, steps[:k], strict=True)]
    return new_poses, [x + d for x, d in zip(uv, steps[k:], strict=True)]


def analytic(term, poses, uv):
    e = term.evaluate(poses, uv)
    return e.values, list(e.pose_jacobians) + list(e.uv_jacobians)


def numeric(term, poses, uv, eps=1e-6):
    """Central differences through the retraction, one (m, size, d) block per variable.

    Also returns a mask of the instances where the forward and backward differences
    agree: the signed distance of a mesh has kinks (inside, where two faces are equally
    near), and an instance whose step crosses one is not a test of its Jacobian.
    """
    shapes = variables(poses, uv)
    base = term.evaluate(poses, uv).values
    blocks, smooth = [], np.ones(base.shape[0], dtype=bool)
    for index, shape in enumerate(shapes):
        block = np.empty((shape[0], term.size, shape[1]))
        for j in range(shape[1]):
            values = []
            for sign in (1.0, -1.0):
                steps = [np.zeros(s) for s in shapes]
                steps[index][:, j] = sign * eps
                values.append(term.evaluate(*apply(poses, uv, steps)).values)
            forward, backward = (values[0] - base) / eps, (base - values[1]) / eps
            smooth &= np.abs(forward - backward).max(axis=1) < 1e-3 * max(
                1.0, np.abs(forward).max()
            )
            block[:, :, j] = (values[0] - values[1]) / (2 * eps)
        blocks.append(block)
    return blocks, smooth


@pytest.mark.parametrize(("name", "builder"), BUILDERS, ids=IDS)
@settings(max_examples=20, deadline=None)
@given(seed=seeds)
def test_jacobian_matches_central_differences(name, builder, seed):
    rng = np.random.default_rng(seed)
    term, poses, uv = builder(rng)
    poses, uv = perturbed(rng, poses, uv, angle=0.3, length=0.3)
    _, blocks = analytic(term, poses, uv)
    approximations, smooth = numeric(term, poses, uv)
    assert smooth.mean() >= 0.75
    for exact, approx in zip(blocks, approximations, strict=True):
        scale = max(1.0, np.abs(exact).max())
        assert np.abs(exact - approx)[smooth].max() / scale < 1e-6


@pytest.mark.parametrize(("name", "builder"), BUILDERS, ids=IDS)
@settings(max_examples=10, deadline=None)
@given(seed=seeds)
def test_taylor_remainder_is_second_order(name, builder, seed):
    rng = np.random.default_rng(seed)
    term, poses, uv = builder(rng)
    poses, uv = perturbed(rng, poses, uv, angle=0.3, length=0.3)
    values, blocks = analytic(term, poses, uv)
    direction = [rng.normal(size=s) for s in variables(poses, uv)]
    linear = sum(np.einsum("mkd,md->mk", j, d) for j, d in zip(blocks, direction, strict=True))
    remainders = []
    for h in (1e-4, 1e-5):
        moved = term.evaluate(*apply(poses, uv, [h * d for d in direction])).values
        remainders.append(np.abs(moved - values - h * linear).max())
    first_order = h * np.abs(linear).max()
    if remainders[0] < 1e-12 * max(1.0, first_order):
        return  # the residual is linear along this direction
    assert remainders[0] / max(remainders[1], 1e-300) > 50.0


@pytest.mark.parametrize(("name", "builder"), BUILDERS, ids=IDS)
@settings(max_examples=15, deadline=None)
@given(seed=seeds)
def test_zero_when_satisfied_and_positive_when_perturbed(name, builder, seed):
    rng = np.random.default_rng(seed)
    term, poses, uv = builder(rng)
    assert energy(term, poses, uv) < 1e-20
    if name == "no_penetration":
        (ra, ta), (rb, _) = poses
        inside = ra[0] @ term.points[0] + ta[0] + 0.1 * rng.normal(size=3)
        poses = [poses[0], (rb, inside[None])]
    else:
        poses, uv = perturbed(rng, poses, uv, angle=0.05, length=0.05)
    assert energy(term, poses, uv) > 1e-8


@pytest.mark.parametrize(("name", "builder"), BUILDERS, ids=IDS)
@settings(max_examples=15, deadline=None)
@given(seed=seeds)
def test_common_rigid_motion_leaves_energy_unchanged(name, builder, seed):
    rng = np.random.default_rng(seed)
    term, poses, uv = builder(rng)
    poses, uv = perturbed(rng, poses, uv, angle=0.2, length=0.2)
    motion_r = exp(rng.normal(size=3) * 2.0)
    motion_t = rng.normal(size=3) * 3.0
    moved = [(motion_r @ r, t @ motion_r.T + motion_t) for r, t in poses]
    before = energy(term, poses, uv)
    if name == "point_to_fixed":
        term.targets = term.targets @ motion_r.T + motion_t
    if name == "slope":  # the plane is the world's: it moves with the parts
        term.normals = term.normals @ motion_r.T
    after = energy(term, moved, uv)
    assert after == pytest.approx(before, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize(("name", "builder"), BUILDERS, ids=IDS)
def test_values_alone_equal_those_of_the_full_evaluation(name, builder):
    rng = np.random.default_rng(7)
    term, poses, uv = builder(rng)
    poses, uv = perturbed(rng, poses, uv, angle=0.3, length=0.3)
    np.testing.assert_array_equal(term.values(poses, uv), term.evaluate(poses, uv).values)


def test_every_registry_key_has_a_known_kind():
    from energies.registry import FEATURE_KINDS, VALUE_KINDS

    for entry in ENERGIES.values():
        assert entry.name in CASES
        for key in entry.keys:
            assert key.kind in FEATURE_KINDS + VALUE_KINDS
            assert (key.side is not None) == (key.kind in FEATURE_KINDS), (entry.name, key)
            terms = entry.term if isinstance(entry.term, tuple) else (entry.term,)
            assert key.side is None or all(key.side in term.sides for term in terms)
