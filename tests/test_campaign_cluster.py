"""A campaign on a real Dask cluster, started the way a user starts one (issue: campaigns at scale, point 5).

The test starts ``dask scheduler`` and two ``dask worker`` processes (the ``distributed`` command line) on
127.0.0.1, runs a campaign with ``--scheduler tcp://127.0.0.1:PORT`` and compares its rows with a local run's,
bit for bit; then kills a worker with SIGKILL mid-campaign and checks that every run is there once, with the
local rows.  The campaign names a gains file of its own: the workers get its content, not its path.
"""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from spacemanip.campaign import load_campaign, run_campaign
from spacemanip.cli import main

pytest.importorskip("distributed")
DASK = Path(sys.executable).parent / "dask"

CAMPAIGN = """
[campaign]
runs = 160
seed = 31
gains = "softer.toml"

[dispersions]
"surface.stiffness" = { dist = "loguniform", low = 1e3, high = 1e5 }
"surface.friction" = { dist = "uniform", low = 0.3, high = 0.8 }
"""
GAINS = "[force]\nnormal_ki = 7.0\n"
TASK = 8  # 20 tasks: a worker killed after the first few leaves most of them to the other


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_port(port: int, deadline: float) -> None:
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
            return
        except OSError:
            time.sleep(0.2)
    raise TimeoutError(f"no scheduler on port {port}")


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    if not DASK.exists():
        pytest.skip("the dask command line is not installed beside this Python")
    logs = tmp_path_factory.mktemp("dask-logs")
    port = _free_port()
    repo = Path(__file__).parent.parent
    procs = []

    def start(name: str, *args: str) -> subprocess.Popen:
        log = open(logs / f"{name}.log", "w")  # closed with the process, below
        p = subprocess.Popen([str(DASK), *args], stdout=log, stderr=subprocess.STDOUT, cwd=repo)
        procs.append((p, log))
        return p

    start("scheduler", "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")
    try:
        _wait_for_port(port, time.monotonic() + 60)
        address = f"tcp://127.0.0.1:{port}"
        workers = [
            start(name, "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard", "--name", name)
            for name in ("w1", "w2")
        ]
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=120)
        yield address, workers
    finally:
        for p, log in reversed(procs):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
            log.close()


@pytest.fixture(scope="module")
def campaign_file(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cluster-campaign")
    (folder / "softer.toml").write_text(GAINS)
    path = folder / "cluster.toml"
    path.write_text(CAMPAIGN)
    return path


@pytest.fixture(scope="module")
def local_rows(campaign_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("local") / "results"
    run_campaign(load_campaign(campaign_file), out, workers=1, progress=False, task=TASK)
    return pd.read_parquet(out / "runs.parquet")


def test_a_real_cluster_gives_the_local_rows_bit_for_bit(cluster, campaign_file, local_rows, tmp_path):
    address, _ = cluster
    out = tmp_path / "cluster"
    args = ["campaign", "run", str(campaign_file), "--out", str(out), "--scheduler", address, "--task", str(TASK)]
    assert main(args) == 0
    rows = pd.read_parquet(out / "runs.parquet")
    assert local_rows["in.surface.stiffness"].nunique() == 160
    pd.testing.assert_frame_equal(rows, local_rows)
    assert (out / "gains.toml").read_text() == GAINS


def test_a_worker_killed_mid_campaign_loses_no_run_and_duplicates_none(cluster, campaign_file, local_rows, tmp_path):
    address, workers = cluster
    out = tmp_path / "killed"
    outcome: dict = {}

    def run() -> None:
        try:
            run_campaign(load_campaign(campaign_file), out, scheduler=address, progress=False, task=TASK)
            outcome["ok"] = True
        except BaseException as exc:  # reported below, in the test's thread
            outcome["error"] = exc

    thread = threading.Thread(target=run)
    thread.start()
    deadline = time.monotonic() + 120
    while len(list((out / "chunks").glob("part-*.parquet"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.02)
    stored_at_kill = len(list((out / "chunks").glob("part-*.parquet")))
    workers[1].send_signal(signal.SIGKILL)
    workers[1].wait(timeout=20)
    thread.join(timeout=300)
    assert not thread.is_alive() and outcome.get("ok"), outcome
    assert workers[1].returncode == -signal.SIGKILL
    assert 2 <= stored_at_kill < 160 // TASK, "the kill came after the campaign had ended: nothing was tested"
    rows = pd.read_parquet(out / "runs.parquet")
    assert list(rows["run"]) == list(range(160))  # every run, once
    pd.testing.assert_frame_equal(rows, local_rows)
    assert len(list((out / "chunks").glob("part-*.parquet"))) == 160 // TASK
