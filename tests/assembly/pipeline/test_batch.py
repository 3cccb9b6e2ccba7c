"""`assemble batch`: jobs on a Dask cluster, as serial runs give them, resumable."""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time

import pytest

from tests.helpers import MESHES, ROOT, assemble, chain_spec

pytest.importorskip("distributed")


def manifest(folder, jobs):
    lines = []
    for name, command, args in jobs:
        quoted = ", ".join(json.dumps(str(a)) for a in args)
        lines += ["[[jobs]]", f'name = "{name}"', f'command = "{command}"', f"args = [{quoted}]"]
    path = folder / "jobs.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def mixed(tmp_path):
    spec = chain_spec(tmp_path)
    library = tmp_path / "library"
    library.mkdir()
    for stem in ("elbow_90", "elbow_45", "pipe_straight_250"):
        shutil.copy(MESHES / f"{stem}.stl", library)
    return [
        ("chain", "run", [spec.name]),
        ("chain-sqp", "run", [spec.name, "--method", "sqp"]),
        ("flight", "spacetime", [MESHES / "flight_obstacles.toml"]),
        ("elbow", "fit", [MESHES / "elbow_90.stl", MESHES / "elbow_90.stl", "--samples", "500"]),
        ("which", "identify", [MESHES / "elbow_45.stl", "library", "--samples", "500"]),
        ("missing", "run", ["missing.toml"]),
    ]


def records(folder):
    lines = (folder / "results.jsonl").read_text().splitlines()
    return {record["job"]: record for record in map(json.loads, lines)}


def without_times(report):
    return {k: v for k, v in report.items() if "seconds" not in k}


def test_a_local_cluster_gives_what_serial_runs_give(tmp_path):
    jobs = mixed(tmp_path)
    status, out, err = assemble(
        "batch", manifest(tmp_path, jobs), "-o", tmp_path / "batch", "--workers", "2"
    )
    assert status == 1 and "1 of 6 failed: missing" in out, out + err
    found = records(tmp_path / "batch")
    assert set(found) == {name for name, _, _ in jobs}
    assert found["missing"]["status"] == "error" and found["missing"]["exit"] == 2
    assert "missing.toml" in found["missing"]["error"]
    assert found["which"]["status"] == "identified"
    for name, command, args in jobs[:5]:
        serial = tmp_path / "serial" / name
        # a job reads its inputs from the manifest's folder, as a run of their full paths
        given = [tmp_path / a if (tmp_path / str(a)).exists() else a for a in args]
        assemble(command, *given, "-o", serial, cwd=tmp_path)
        batch = tmp_path / "batch" / name
        mine = json.loads((batch / "report.json").read_text())
        theirs = json.loads((serial / "report.json").read_text())
        assert without_times(mine) == without_times(theirs), name
        assert found[name]["status"] == theirs["status"]
        if command == "run":
            assert (batch / "poses.json").read_bytes() == (serial / "poses.json").read_bytes()


def test_a_killed_batch_resumes_and_redoes_only_the_unfinished_jobs(tmp_path):
    jobs = [
        (f"flight-{k}", "spacetime", [MESHES / "flight_obstacles.toml", "--max-iterations", "60"])
        for k in range(8)
    ]
    path = manifest(tmp_path, jobs)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    command = [sys.executable, "-m", "assembly.cli", "batch", str(path), "-o", str(out)]
    process = subprocess.Popen(
        [*command, "--workers", "1"], env=env, start_new_session=True,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    results = out / "results.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and (not results.is_file() or len(records(out)) < 2):
        time.sleep(0.2)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    before = records(out)
    assert 2 <= len(before) < len(jobs)
    status, stdout, err = assemble("batch", path, "-o", out, "--workers", "1")
    assert status == 0, stdout + err
    assert (
        f"{len(jobs) - len(before)} job" in stdout and f"run, {len(before)} done before" in stdout
    )
    lines = [json.loads(line) for line in results.read_text().splitlines() if line.startswith("{")]
    names = [line["job"] for line in lines if "job" in line]
    assert sorted(set(names)) == sorted(name for name, _, _ in jobs)
    assert len(names) == len(jobs)  # none redone
    after = records(out)
    for name, record in before.items():
        assert after[name] == record


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_batch_reaches_a_running_scheduler(tmp_path):
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    scheduler = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
         "--port", str(port), "--dashboard-address", ":0"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    worker = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
         "--nworkers", "1", "--no-dashboard"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    try:
        jobs = mixed(tmp_path)[:2]
        status, out, err = assemble(
            "batch", manifest(tmp_path, jobs), "-o", tmp_path / "out", "--scheduler", address
        )
        assert status == 0, out + err
        assert {r["status"] for r in records(tmp_path / "out").values()} == {"underconstrained"}
    finally:
        for process in (worker, scheduler):
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


@pytest.mark.parametrize(
    ("text", "where"),
    [
        ("[[jobs]]\nname = 'a'\ncommand = 'dance'\n", "jobs[0].command"),
        ("[[jobs]]\nname = 'a/b'\ncommand = 'run'\n", "jobs[0].name"),
        ("[[jobs]]\nname = 'a'\ncommand = 'run'\n[[jobs]]\nname = 'a'\ncommand = 'run'\n",
         "jobs[1].name"),
        ("[[jobs]]\nname = 'a'\ncommand = 'run'\nargs = ['x', '-o', 'y']\n", "jobs[0].args"),
        ("[[jobs]]\nname = 'a'\ncommand = 'run'\nargs = 'x'\n", "jobs[0].args"),
        ("title = 'no jobs'\n", "title"),
        ("jobs = []\n", "jobs"),
    ],
)  # fmt: skip
def test_a_bad_manifest_gives_one_line_and_runs_nothing(tmp_path, text, where):
    path = tmp_path / "jobs.toml"
    path.write_text(text)
    status, out, err = assemble("batch", path, "-o", tmp_path / "out")
    assert status == 2 and err.count("\n") == 1 and f": {where}:" in err, err
    assert not (tmp_path / "out").exists()


def worker_settings():
    import dask

    return os.environ.get("MALLOC_TRIM_THRESHOLD_"), dask.config.get(
        "distributed.worker.profile.enabled"
    )


def test_the_workers_a_batch_starts_run_without_the_profiler_and_trimming():
    import dask
    from dask.distributed import Client, LocalCluster

    from assembly.pipeline.batch import lean_workers

    with dask.config.set(lean_workers()):
        cluster = LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None)
    with cluster, Client(cluster) as client:
        assert client.submit(worker_settings).result() == (None, False)


def test_a_job_runs_its_pipeline_in_place_printing_nothing(
    tmp_path, spec_file, monkeypatch, capsys
):
    from assembly.pipeline.batch import run_job

    spec = spec_file()

    def refused(path):
        raise AssertionError(f"a job changed folder to {path}")

    monkeypatch.setattr(os, "chdir", refused)
    job = {"name": "chain", "command": "run", "args": [spec.name]}
    record = run_job(job, str(tmp_path), str(tmp_path / "batch"))
    assert (record["exit"], record["status"], record["error"]) == (0, "underconstrained", None)
    assert (tmp_path / "batch" / "chain" / "report.json").is_file()
    bad = run_job({**job, "args": [spec.name, "--nope"]}, str(tmp_path), str(tmp_path / "batch"))
    assert bad["exit"] == 2 and "unrecognized arguments: --nope" in bad["error"]
    assert capsys.readouterr() == ("", "")


def test_a_results_file_with_lines_that_are_no_records_reruns_their_jobs(tmp_path):
    spec = chain_spec(tmp_path)
    path = manifest(tmp_path, [("chain", "run", [spec.name])])
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.jsonl").write_text('{"job": "chain", "status": "converged"}\n[1, 2]\n"x"\n')
    status, stdout, err = assemble("batch", path, "-o", out, "--workers", "1")
    assert status == 0, stdout + err
    assert "1 job run" in stdout, stdout
    lines = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    ran = [line for line in lines if isinstance(line, dict) and "exit" in line]
    assert [(line["job"], line["exit"]) for line in ran] == [("chain", 0)]


def test_a_results_file_that_is_a_folder_is_refused_before_any_job_runs(tmp_path):
    spec = chain_spec(tmp_path)
    path = manifest(tmp_path, [("chain", "run", [spec.name])])
    out = tmp_path / "out"
    (out / "results.jsonl").mkdir(parents=True)
    status, stdout, err = assemble("batch", path, "-o", out, "--workers", "1")
    assert status == 2 and "results.jsonl is not a file" in err and err.count("\n") == 1, err
    assert sorted(p.name for p in out.iterdir()) == ["results.jsonl"]
