"""Every term of the registry is a ``Term``: the protocol the problem reads terms by."""

import numpy as np
import pytest

from energies.registry import ENERGIES
from energies.terms import Term
from tests.energies.cases import CASES

BUILDERS = [(name, builder) for name, builders in CASES.items() for builder in builders]


@pytest.mark.parametrize(("name", "builder"), BUILDERS, ids=[b.__name__ for _, b in BUILDERS])
def test_every_registered_term_is_a_term(name, builder):
    term, poses, uv = builder(np.random.default_rng(0))
    assert isinstance(term, Term)
    classes = ENERGIES[name].term
    assert isinstance(term, classes if isinstance(classes, tuple) else (classes,))
    assert len(term.sides) == len(poses) and len(term.uv_sides) == len(uv)
    assert term.values(poses, uv).shape == (term.count, term.size)


def test_an_object_without_evaluate_is_no_term():
    class Partial:
        sides, uv_sides, size, inequality, count = ("a",), (), 1, False, 1

        def values(self, poses, uv):
            return np.zeros((1, 1))

    assert not isinstance(Partial(), Term)
