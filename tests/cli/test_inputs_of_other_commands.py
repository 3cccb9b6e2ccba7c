"""Every command given another command's input says which command takes it."""

import pytest

from tests.helpers import MESHES, assemble


def test_run_given_a_spacetime_spec_names_spacetime():
    status, out, err = assemble("run", MESHES / "flight_obstacles.toml", "-o", "unused")
    assert status == 2 and out == ""
    assert "a spacetime spec, not an assembly spec; give it to `assemble spacetime`" in err


@pytest.mark.parametrize("command", ["spacetime", "batch"])
def test_spacetime_and_batch_given_an_assembly_spec_name_run(command, tmp_path):
    status, _, err = assemble(command, MESHES / "demo.toml", "-o", tmp_path / "out")
    assert status == 2 and "an assembly spec" in err and "`assemble run`" in err
    assert not (tmp_path / "out").exists()


def test_check_and_motion_given_a_manifest_name_batch(tmp_path):
    manifest = tmp_path / "jobs.toml"
    manifest.write_text('[[jobs]]\nname = "a"\ncommand = "run"\nargs = ["spec.toml"]\n')
    for argv in (["check", manifest], ["motion", manifest, "-o", tmp_path / "out"]):
        status, _, err = assemble(*argv)
        assert status == 2 and "a batch manifest" in err and "`assemble batch`" in err


def test_fit_given_a_spec_names_run(tmp_path):
    status, _, err = assemble("fit", MESHES / "demo.toml", MESHES / "elbow_90.stl", "-o", tmp_path)
    assert status == 2 and "an assembly spec, for `assemble run`, not a mesh" in err


def test_the_output_option_names_its_default():
    for command in ("run", "fit", "spacetime", "motion", "identify", "batch", "demo"):
        status, out, _ = assemble(command, "--help")
        assert status == 0 and "(default: out, in the current folder)" in " ".join(out.split())
