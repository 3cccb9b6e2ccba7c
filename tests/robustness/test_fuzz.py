"""Mutated specs through ``check`` and ``run`` / ``spacetime``: each is refused in one
line and exit 2 with nothing written, or solved (exit 0 or 1) with outputs that parse
and rigid poses. ``FUZZ_EXAMPLES`` sets the examples per command (CI: 15,
derandomized); ``scripts/fuzz.py`` runs many more, each in a subprocess."""

import os

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from tests.robustness.fuzzing import mutated, outcome, run_in_process, sources, written

EXAMPLES = int(os.environ.get("FUZZ_EXAMPLES", "15"))
SOURCES = sources()


@pytest.mark.parametrize("command", sorted(SOURCES))
def test_a_mutated_spec_is_refused_in_one_line_or_solved_with_outputs_that_parse(
    tmp_path_factory, command
):
    @settings(
        max_examples=EXAMPLES,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(document=mutated(SOURCES[command]), _=st.just(None))
    def property_holds(document, _):
        folder = tmp_path_factory.mktemp("fuzz")
        spec = written(document, folder)
        assume(spec is not None)
        if command == "run":
            status, err = run_in_process(["check", spec])
            assert status in (0, 1, 2) and "Traceback" not in err, err
        out = folder / "out"
        status, err = run_in_process([command, spec, "-o", out])
        outcome(status, err, out)

    property_holds()
