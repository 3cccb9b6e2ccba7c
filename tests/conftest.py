import functools
import gc

import pytest
from hypothesis import settings

from tests.helpers import chain_spec

# The same examples on every run: a failure seen once can be seen again.
settings.register_profile("repeatable", derandomize=True, print_blob=True)
settings.load_profile("repeatable")


def pytest_unconfigure(config):
    """Free cached libigl trees before the interpreter tears its modules down."""
    from tests.energies import cases

    cases.sphere_mesh.cache_clear()
    cases.box_mesh.cache_clear()
    gc.collect()


@pytest.fixture
def spec_file(tmp_path):
    """A writer of spec files in the test's folder: ``spec_file(text=CHAIN,
    name="spec.toml")`` writes ``text`` with ``{pipe}``, ``{elbow}`` and ``{short}``
    naming the shipped meshes relative to it, and returns its path."""
    return functools.partial(chain_spec, tmp_path)
