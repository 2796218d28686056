"""`spool sweep --scheduler` on a Dask cluster that is not this process (issue 19): a scheduler and
workers started as separate processes whose working folder has no dist/ and no out/ and whose own
spool finds no FMU; the sweep ships the FMUs to them and brings every case's files back."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from exercise import DIST
from spool.scenarios import run_scenario

DASK = Path(sys.executable).parent / "dask"
GRID = (300.0, 600.0)


def start(args, cwd, env, log):
    return subprocess.Popen([str(DASK), *args], cwd=cwd, env=env, stdout=log, stderr=subprocess.STDOUT)


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and two single-threaded workers in their own processes: (address, worker folder)."""
    if not DASK.is_file():
        pytest.skip("the dask command is not installed")
    home, empty = tmp_path / "worker-home", tmp_path / "no-fmus"
    home.mkdir()
    empty.mkdir()
    env = {**os.environ, "SPOOL_DIST": str(empty)}  # the workers' own spool finds no FMU
    file = tmp_path / "scheduler.json"
    log = open(tmp_path / "cluster.log", "w")
    procs = [start(["scheduler", "--scheduler-file", str(file), "--port", "0", "--no-dashboard"], home, env, log)]
    try:
        for _ in range(300):
            if file.is_file() and file.stat().st_size:
                break
            time.sleep(0.1)
        procs.append(start(["worker", "--scheduler-file", str(file), "--nworkers", "2", "--nthreads", "1",
                            "--no-dashboard"], home, env, log))
        yield json.loads(file.read_text())["address"], home
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        log.close()


def test_a_sweep_runs_on_workers_that_have_none_of_the_clients_files(cluster, tmp_path):
    address, home = cluster
    out = tmp_path / "client-out"
    r = subprocess.run([sys.executable, "-m", "spool", "sweep", "genset-load-step", "--engine", "simplified",
                        "--grid", "to-kw=" + ",".join(f"{g:g}" for g in GRID), "--after-s", "2",
                        "--fmu", str(DIST), "--scheduler", address, "--keep-cases", "--out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(open(out / "sweep.csv")))
    assert [float(row["to-kw"]) for row in rows] == list(GRID)
    assert all(not row["error"] for row in rows), rows
    # every case's files came back to the client; the workers' folder stayed empty
    cases = sorted((out / "cases").iterdir())
    assert len(cases) == len(GRID)
    for case in cases:
        assert {"summary.json", "trace.csv", "speed.png"} <= {f.name for f in case.iterdir()}
    assert list(home.iterdir()) == []
    # the shipped FMU gives what the client's own gives
    for row, kw in zip(rows, GRID):
        direct = run_scenario("genset-load-step", {"engine": "simplified", "to-kw": kw, "after-s": 2.0,
                                                   "fmu": str(DIST)}).summary
        assert float(row["frequency_nadir_hz"]) == pytest.approx(direct["frequency_nadir_hz"], rel=1e-12)
