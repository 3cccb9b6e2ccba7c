import gc

from hypothesis import settings

# The same examples on every run: a failure seen once can be seen again.
settings.register_profile("repeatable", derandomize=True, print_blob=True)
settings.load_profile("repeatable")


def pytest_unconfigure(config):
    """Free cached libigl trees before the interpreter tears its modules down."""
    from tests.energies import cases

    cases.sphere_mesh.cache_clear()
    cases.box_mesh.cache_clear()
    gc.collect()
