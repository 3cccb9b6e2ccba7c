import gc


def pytest_unconfigure(config):
    """Free cached libigl trees before the interpreter tears its modules down."""
    from tests.energies import cases

    cases.sphere_mesh.cache_clear()
    cases.box_mesh.cache_clear()
    gc.collect()
