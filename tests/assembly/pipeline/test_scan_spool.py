"""Scan to spool through ``assemble run``: two flanges found in synthetic site scans of
several seeds, noise levels and outlier shares, the spool between them cut to length,
and each cut's ± against the cut on the true flanges."""

import csv
import json

import numpy as np
import pytest

from assembly.cli.main import main
from assembly.pipeline.run import run_spec
from assembly.pipeline.scan_site import spool_spec, write_site
from assembly.pipeline.uncertainty import cut_sensitivities
from energies.rotations import exp

SITES = [(1, 0.5, 0.15), (2, 0.3, 0.05), (3, 0.8, 0.25), (4, 0.5, 0.15), (5, 0.5, 0.0)]
TRAVEL = "travel.length"  # the piece rounded to the millimetre: the others take its cut
COVERED = 0.8  # of the 20 truths within ±: 95% expected (all 20 at these seeds)


def solved(report, key="solved"):
    """``{parameter: value}`` of a run's report (``key``: ``solved``, or ``cut``)."""
    return {e["parameter"]: e[key] for e in report["parameters"]["solved"]}


def truths(folder, site, seed, scanned):
    """``{parameter: true value}`` on the true flanges: the travel's (rounded) solved
    length, and the other pieces with the travel cut as the ``scanned`` run cut it."""
    spec = folder / "truth.toml"
    spec.write_text(spool_spec(site, seed, truth=True))
    found = solved(run_spec(spec).summary.report)
    spec.write_text(spool_spec(site, seed, truth=True, travel=solved(scanned, "cut")[TRAVEL]))
    held = solved(run_spec(spec).summary.report)
    return {name: found[name] if name == TRAVEL else held[name] for name in found}


def test_the_cuts_on_scanned_flanges_hold_the_true_cuts_within_their_plus_minus(tmp_path):
    inside, count = 0, 0
    for seed, noise, outliers in SITES:
        spec, site = write_site(tmp_path / str(seed), seed, noise, outliers)
        out = tmp_path / f"out{seed}"
        assert main(["run", str(spec), "-o", str(out)]) == 0
        report = json.loads((out / "report.json").read_text())
        assert report["status"] == "converged"
        assert [f["status"] for f in report["fits"]] == ["converged", "converged"]
        for fit in report["fits"]:
            assert fit["noise"] == pytest.approx(noise, rel=0.25)
            assert "spin about" in fit["symmetry"]
        with open(out / "cutlist.csv") as rows:
            cuts = {row["part"]: row for row in csv.DictReader(rows)}
        assert cuts["travel"]["plus_minus"] and not cuts["spool_1"]["plus_minus"]
        truth = truths(tmp_path / str(seed), site, seed, report)
        for entry in report["parameters"]["solved"]:
            name, half = entry["parameter"], entry["plus_minus"]
            value = entry["solved"] if entry["rounded"] else entry["cut"]
            assert abs(value - truth[name]) < 4.0 * half, name
            inside += abs(value - truth[name]) <= half
            count += 1
    assert inside >= COVERED * count, f"{inside} of {count} true cuts within their ±"


def test_the_sensitivities_of_the_cuts_are_those_of_the_solve(tmp_path):
    spec_path, site = write_site(tmp_path, 0)
    truth_spec = tmp_path / "truth.toml"
    truth_spec.write_text(spool_spec(site, 0, truth=True))
    outcome = run_spec(truth_spec)
    spec, rounding = outcome.prepared.spec, outcome.solved.rounding
    fitted = [spec.index["nozzle_a"], spec.index["nozzle_b"]]
    names, sensitivity = cut_sensitivities(spec, rounding, fitted)
    report = outcome.summary.report
    rounded = [e["rounded"] for e in report["parameters"]["solved"]]
    assert names == list(solved(report)) and rounded == [False, True, False, False]

    def values(report):  # as the cut list gives them: the travel solved, the others cut
        return np.where(
            rounded, list(solved(report).values()), list(solved(report, "cut").values())
        )

    base = values(report)
    for column, step in ((2, 0.01), (4, 1e-4), (11, 1e-4)):
        poses = [pose.copy() for pose in site.flanges]
        part, axis = divmod(column, 6)
        delta = np.zeros(6)
        delta[axis] = step
        poses[part][:3, :3] = exp(delta[3:]) @ poses[part][:3, :3]
        poses[part][:3, 3] += delta[:3]
        truth_spec.write_text(spool_spec(type(site)(**{**vars(site), "flanges": poses}), 0, True))
        moved = values(run_spec(truth_spec).summary.report)
        np.testing.assert_allclose(
            (moved - base) / step, sensitivity[:, column], rtol=0.02, atol=0.02
        )
