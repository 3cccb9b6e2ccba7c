"""`assemble view` opens the folder of every command that writes one."""

import json
import shutil

from PIL import Image

from tests.helpers import MESHES, assemble


def test_an_identification_is_shown_as_the_scan_with_its_best_part(tmp_path):
    library = tmp_path / "library"
    library.mkdir()
    for stem in ("elbow_90", "elbow_45"):
        shutil.copy(MESHES / f"{stem}.stl", library)
    out = tmp_path / "out"
    status, _, err = assemble(
        "identify", MESHES / "elbow_45.stl", library, "--samples", "500", "-o", out
    )
    assert status == 0, err
    report = json.loads((out / "report.json").read_text())
    assert report["files"]["candidates"]["elbow_45"] == str((library / "elbow_45.stl").resolve())
    status, stdout, err = assemble("view", out)
    assert status == 0 and stdout == f"no display: wrote {out / 'view.png'}\n", err
    assert Image.open(out / "view.png").size == (1600, 800)

    for best in (["elbow_45"], {"part": ["elbow_45"]}, {"part": "elbow_45"}):
        report["candidates"][0] = best
        report["files"]["candidates"] = ["elbow_45"] if isinstance(best, dict) else {}
        (out / "report.json").write_text(json.dumps(report))
        status, _, err = assemble("view", out)
        assert status == 2 and err.count("\n") == 1, err
        assert "report.json: files: names no mesh of the best part" in err


def test_a_batch_folder_names_the_job_folders_to_view(tmp_path):
    (tmp_path / "job_a").mkdir()
    (tmp_path / "job_a" / "report.json").write_text('{"command": "run"}\n')
    (tmp_path / "results.jsonl").write_text('{"job": "job_a"}\n')
    status, _, err = assemble("view", tmp_path)
    assert status == 2 and err.count("\n") == 1
    assert "a batch's folder holds a folder a job; view one of them" in err and "job_a" in err


def test_a_folder_of_no_command_says_so(tmp_path):
    status, _, err = assemble("view", tmp_path)
    assert status == 2 and "report.json: not found" in err
