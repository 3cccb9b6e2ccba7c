"""The pipeline runs every command headless: typed outcomes, nothing printed, files
written only where an output folder is given, progress to the caller's ``Progress``."""

import json

import numpy as np
import pytest

from assembly.core.errors import InputError
from assembly.core.status import Status
from assembly.pipeline import check, fit, flight, run
from assembly.pipeline.progress import stage, steps
from tests.helpers import MESHES


class Kept:
    """A Progress that keeps its lines."""

    def __init__(self):
        self.lines = []

    def line(self, text):
        self.lines.append(text)


def test_a_spec_runs_without_printing_or_writing(spec_file, tmp_path, capsys):
    outcome = run.run_spec(spec_file())
    assert outcome.summary.status is Status.UNDERCONSTRAINED and outcome.summary.folder is None
    assert outcome.summary.report["command"] == "run"
    assert outcome.summary.lines[0].startswith("three pieces: underconstrained (newton)")
    assert set(outcome.poses) == {"base", "bend", "spool"}
    assert capsys.readouterr() == ("", "")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.toml"]


def test_a_run_writes_the_folder_it_is_given(spec_file, tmp_path):
    outcome = run.run_spec(spec_file(), tmp_path / "out")
    assert outcome.summary.folder == tmp_path / "out"
    written = json.loads((tmp_path / "out" / "report.json").read_text())
    assert written["status"] == "underconstrained" and written == json.loads(
        outcome.summary.to_json()
    )
    poses = json.loads((tmp_path / "out" / "poses.json").read_text())
    for name, pose in outcome.poses.items():
        np.testing.assert_array_equal(poses[name], pose)


def test_check_counts_the_freedoms_without_solving(spec_file):
    outcome = check.check_spec(spec_file())
    assert outcome.summary.status is Status.VALID and outcome.summary.exit_code == 0
    assert "1 degree of freedom left" in outcome.summary.lines
    assert outcome.summary.report["dof_total"] == 1


def test_a_fit_and_a_flight_return_their_outcomes():
    fitted = fit.fit_files(MESHES / "elbow_90.stl", MESHES / "elbow_90.stl", samples=500)
    assert fitted.summary.status is Status(fitted.result.status)
    assert fitted.summary.report["samples"] == fitted.result.samples
    flown = flight.fly(MESHES / "flight_obstacles.toml")
    assert flown.summary.status is Status.CONVERGED
    assert flown.trajectory.x.shape == (flown.problem.samples, 3)


def test_bad_input_is_an_input_error_of_the_library(tmp_path):
    with pytest.raises(InputError) as raised:
        run.run_spec(tmp_path / "missing.toml")
    assert raised.value.file.endswith("missing.toml") and raised.value.where == "file"


def test_a_stage_tells_its_progress_only_past_a_second(monkeypatch):
    kept = Kept()
    with stage(kept, "quick"):
        pass
    clock = iter([0.0, 2.5])
    monkeypatch.setattr("assembly.pipeline.progress.time.perf_counter", lambda: next(clock))
    with stage(kept, "slow"):
        pass
    assert kept.lines == ["slow: 2.5 s"]


def test_steps_are_told_with_their_time_once_the_stage_is_slow(monkeypatch):
    kept = Kept()
    clock = iter([10.0, 10.5, 12.0])
    monkeypatch.setattr("assembly.pipeline.progress.time.perf_counter", lambda: next(clock))
    tell = steps(kept)
    tell("screened 1 of 3 parts")
    tell("fitted elbow_90")
    assert kept.lines == ["fitted elbow_90: 2.0 s"]


def test_a_flight_exact_to_its_round_off_is_feasible_however_fine_its_step():
    from assembly.core.status import Status
    from assembly.dynamics.particle import Particle, solve
    from assembly.pipeline.flight import flight_status

    problem = Particle(samples=500_000)
    problem.positions += [(0.0, np.zeros(3)), (1.0, np.array([1.0, 0.0, 0.0]))]
    problem.velocities += [(0.0, np.zeros(3)), (1.0, np.zeros(3))]
    trajectory = solve(problem)
    assert trajectory.dynamics_violation > 1e-6 * 9.81  # round-off of 1 / h^2 = 2.5e11
    assert flight_status(problem, trajectory) is Status.CONVERGED
