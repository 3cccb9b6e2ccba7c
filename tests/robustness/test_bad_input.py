"""Every bad input: exit status 2, one line on stderr naming file and place, no output."""

import pytest

from tests.helpers import CHAIN, assemble


def replace(old, new, count=1):
    assert old in CHAIN
    return CHAIN.replace(old, new, count)


CASES = {
    "a list as a pipe's size": (
        replace('mesh = "{short}"', 'kind = "pipe"\nsize = ["2"]\nlength = 100.0'),
        "parts.spool.size: expected text such as \"2\", got ['2']",
    ),
    "a list as a pipe's schedule": (
        replace('mesh = "{short}"', 'kind = "pipe"\nsize = "2"\nschedule = [40]\nlength = 9.0'),
        "parts.spool.schedule: expected text such as",
    ),
    "missing mesh": (
        replace('mesh = "{elbow}"', 'mesh = "nowhere/elbow.stl"'),
        "parts.bend.mesh: file not found: nowhere/elbow.stl",
    ),
    "corrupt mesh": (replace('mesh = "{elbow}"', 'mesh = "corrupt.stl"'), "parts.bend.mesh"),
    "empty mesh": (replace('mesh = "{elbow}"', 'mesh = "empty.obj"'), "parts.bend.mesh"),
    "unknown part": (
        replace('a = "bend.outlet"', 'a = "bnd.outlet"'),
        "constraints[1].a: unknown part 'bnd'; did you mean 'bend'?",
    ),
    "unknown feature": (
        replace('b = "spool.inlet"', 'b = "spool.inlt"'),
        "constraints[1].b: part 'spool' has no port 'inlt'; did you mean 'inlet'?",
    ),
    "duplicate part": (CHAIN + '\n[parts.bend]\nmesh = "x.stl"\n', "part 'bend' is declared twice"),
    "unknown type": (
        replace('type = "mate"', 'type = "mates"'),
        "constraints[0].type: unknown constraint type 'mates'; did you mean 'mate'?",
    ),
    "unknown key": (
        replace("twist = 0.0", "twits = 0.0"),
        "constraints[0].twits: unknown key 'twits'; did you mean 'twist'?",
    ),
    "nan": (
        replace("position = [3.0, -2.0, 255.0]", "position = [nan, -2.0, 255.0]"),
        "parts.bend.position[0]: expected a finite number, got nan",
    ),
    "infinite": (replace("twist = 0.0", "twist = inf"), "constraints[0].twist: expected a finite"),
    "wrong type": (
        replace("fixed = true", 'fixed = "yes"'),
        "parts.base.fixed: expected true or false, got 'yes'",
    ),
    "zero axis": (
        CHAIN + "\n[parts.spool.ports]\nside = {{ origin = [0, 0, 0], axis = [0, 0, 0] }}\n",
        "parts.spool.ports.side.axis: a direction must not have zero length",
    ),
    "unknown method": (
        replace("tolerance = 1e-14", 'tolerance = 1e-14\nmethod = "newtn"'),
        "solver.method: unknown method 'newtn'; did you mean 'newton'?",
    ),
    "hard for newton": (
        replace("twist = 0.0", "twist = 0.0\nhard = true"),
        "constraints[0].hard: method 'newton' cannot take hard constraints",
    ),
    "bad toml": (replace("twist = 0.0", "twist = = 0.0"), "line 24: invalid TOML: Invalid value"),
    "a list as the name": (
        replace('name = "three pieces"', "name = []"),
        "name: expected text, got []",
    ),
    "a twist past any angle": (
        replace("twist = 0.0", "twist = 1000001.0"),
        "constraints[0].twist: expected at most",
    ),
    "not a vector": (
        replace("rotation = [4.0, 3.0, -5.0]", "rotation = [4.0, 3.0]"),
        "parts.bend.rotation: expected a list of 3 numbers",
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_gives_one_line_and_status_2(tmp_path, spec_file, case):
    text, expected = CASES[case]
    (tmp_path / "corrupt.stl").write_bytes(b"solid x\nfacet normal 0 0 1 garbage\n\x00\x01\x02")
    (tmp_path / "empty.obj").write_text("# nothing\nv 0 0 0\nv 1 0 0\n")
    spec = spec_file(text)
    status, out, err = assemble("run", spec, "-o", tmp_path / "out")
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"error: {spec}: ")
    assert expected in lines[0]
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_a_bad_method_on_the_command_line_names_the_option(tmp_path, spec_file):
    status, _, err = assemble(
        "run", spec_file(), "--method", "nlopt:LD_SLSQPP", "-o", tmp_path / "out"
    )
    assert status == 2
    assert "--method: unknown nlopt algorithm 'LD_SLSQPP'; did you mean nlopt:LD_SLSQP?" in err
    assert not (tmp_path / "out").exists()


def test_the_spec_file_is_not_modified(tmp_path, spec_file):
    spec = spec_file()
    before = spec.read_bytes()
    assemble("run", spec, "-o", tmp_path / "out")
    assert spec.read_bytes() == before


@pytest.mark.parametrize(
    "arguments, expected",
    [
        (["run", "{spec}", "--snap", "abc"], "error: assemble run: argument --snap: invalid float"),
        (
            ["view", "{out}", "--view", "diag"],
            "error: assemble view: argument --view: invalid choice",
        ),
        (["demo", "nope"], "error: assemble demo: argument demo: invalid choice: 'nope'"),
        (["fit", "{spec}"], "error: assemble fit: the following arguments are required: target"),
        ([], "error: assemble: the following arguments are required: command"),
    ],
)
def test_arguments_the_grammar_refuses_give_one_line(tmp_path, spec_file, arguments, expected):
    filled = [a.format(spec=spec_file(), out=tmp_path / "out") for a in arguments]
    status, out, err = assemble(*filled, "-o", tmp_path / "out") if filled else assemble()
    assert status == 2
    assert err.strip().splitlines() == [err.strip()], err
    assert err.startswith(expected) and "--help)" in err
    assert not (tmp_path / "out").exists()


def test_an_empty_method_on_the_command_line_is_refused(tmp_path, spec_file):
    status, _, err = assemble("run", spec_file(), "--method", "", "-o", tmp_path / "out")
    assert status == 2
    assert "--method: unknown method ''" in err
    assert not (tmp_path / "out").exists()
