"""Hostile inputs through every command: each is refused in one line and exit 2 with
nothing written, or solved (exit 0 or 1) with outputs that parse and rigid poses, the
inputs left as they were. ``FUZZ_EXAMPLES`` sets the mutated specs per source (CI: 15,
derandomized) and ``FUZZ_CASES`` the seeded cases per command (CI: 2);
``scripts/fuzz.py`` runs thousands, each in a process of its own."""

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from tests.helpers import assemble
from tests.robustness.fuzzing import mutated, outcome, run_in_process, written
from tests.robustness.hostile import (
    MAKERS,
    Shipped,
    case,
    fingerprint,
    kept,
    run_documents,
    spacetime_documents,
)

EXAMPLES = int(os.environ.get("FUZZ_EXAMPLES", "15"))
CASES = int(os.environ.get("FUZZ_CASES", "2"))
SOURCES = {
    ("run", "chain"): run_documents()["chain"],
    ("run", "every constraint"): run_documents()["every constraint"],
    ("spacetime", "flight"): spacetime_documents()["flight"],
}
IN_A_PROCESS_OF_ITS_OWN = {"batch", "demo"}  # Dask's workers; the demo's folder


@pytest.mark.parametrize("source", sorted(SOURCES), ids=" ".join)
def test_a_mutated_spec_is_refused_in_one_line_or_solved_with_outputs_that_parse(
    tmp_path_factory, source
):
    command = source[0]

    @settings(
        max_examples=EXAMPLES,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(document=mutated(SOURCES[source]), _=st.just(None))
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


@pytest.fixture(scope="module")
def shipped(tmp_path_factory):
    return Shipped(tmp_path_factory.mktemp("shipped"))


@pytest.mark.parametrize("command", sorted(MAKERS))
def test_hostile_cases_of_every_command_keep_the_property(tmp_path, shipped, command):
    for seed in range(CASES):
        folder = tmp_path / f"case{seed}"
        folder.mkdir()
        drawn = case(np.random.default_rng([seed, len(command)]), shipped, folder, command)
        for run in drawn.runs:
            before = fingerprint(folder)
            if command in IN_A_PROCESS_OF_ITS_OWN:
                status, _, err = assemble(*run.argv, cwd=folder, timeout=120)
            else:
                status, err = run_in_process(run.argv)
            kept(run, status, err, before, fingerprint(folder))
