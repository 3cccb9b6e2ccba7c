"""One vocabulary of outcomes: the Status table, the Summary, the report's text."""

import json

import pytest

from assembly.core.status import BAD_INPUT, DONE, INTERNAL_ERROR, INTERRUPTED, SUCCESS, Status
from assembly.io.reports import report_json
from assembly.pipeline.summary import LISTED, Summary, listed, plural


@pytest.mark.parametrize("status", list(Status))
def test_every_status_has_an_exit_code_of_0_or_1(status):
    assert status.exit_code == (0 if status in SUCCESS | DONE else 1)


def test_the_statuses_that_succeed_are_those_of_the_contract():
    assert {s.value for s in SUCCESS} == {"converged", "underconstrained", "identified"}
    assert (BAD_INPUT, INTERNAL_ERROR, INTERRUPTED) == (2, 3, 130)


def test_commands_that_solve_nothing_end_in_statuses_of_their_own():
    assert {s.value for s in DONE} == {"valid", "finished", "shown"}
    assert not DONE & SUCCESS and not any(s.success for s in DONE)


def test_a_status_is_written_as_its_value():
    assert json.dumps({"status": Status.AT_BOUND}) == '{"status": "at_bound"}'
    assert f"{Status.POOR_FIT}" == "poor_fit" and Status("time_limit") is Status.TIME_LIMIT


def test_the_report_is_indented_with_a_constraint_a_line():
    report = {
        "command": "run",
        "status": Status.CONVERGED,
        "constraints": [{"type": "mate", "residual": 1e-12}, {"type": "distance", "residual": 0.5}],
        "dof": {"a": 0},
        "parameters": {"cutlist": [{"part": "p", "length": 1.0}], "misfit": None},
    }
    text = report_json(report)
    lines = text.splitlines()
    assert lines[0] == "{" and lines[1] == '  "command": "run",'
    assert '    {"type": "mate", "residual": 1e-12},' in lines
    assert '    {"type": "distance", "residual": 0.5}' in lines
    assert '      {"part": "p", "length": 1.0}' in lines
    assert '  "dof": {"a": 0},' in lines
    assert json.loads(text) == json.loads(json.dumps(report))


def test_a_non_finite_number_is_null_and_named():
    found = json.loads(report_json({"energy": float("inf"), "constraints": [{"r": float("nan")}]}))
    assert found["energy"] is None and found["non_finite"] == ["energy", "constraints[0].r"]


def test_a_summary_reads_its_exit_code_from_its_status():
    summary = Summary("fit", Status.POOR_FIT, {"command": "fit"}, ["a", "b"])
    assert summary.exit_code == 1 and summary.brief_report() == "a\nb"
    assert json.loads(summary.to_json()) == {"command": "fit"}


def test_lists_are_cut_at_the_listed_count():
    names = [f"p{k}" for k in range(LISTED + 2)]
    assert listed(names).endswith(f"p{LISTED - 1} ...") and listed(names[:2]) == "p0, p1"
    assert plural(1, "mate") == "1 mate" and plural(2, "mate") == "2 mates"


def test_a_miss_is_told_along_the_axis_it_is_near_and_in_units():
    from assembly.pipeline.run_summary import direction, miss

    assert direction([0.0, -23.4, 0.5]) == "-y"
    assert direction([3.0, 4.0, 0.0]) == "(0.60, 0.80, 0.00)"
    assert direction([1e-6, 0.0, 0.0]) is None and direction(None) is None
    entry = {
        "residual": 1.0,
        "position_error": 23.4,
        "position_offset": [23.4, 0, 0],
        "angle_error": 0.5,
    }
    assert miss(entry, "mm") == "misses by 23.4 mm along +x and 0.5°"
    assert miss({"residual": 2e-3}, "mm") == "residual 2.00e-03"
