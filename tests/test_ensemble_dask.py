"""Chunks as Dask tasks on a local cluster of worker processes: the same rows as in this process
(to 1e-12), a worker killed mid-run loses no row (Dask reruns its chunk), and the command line
reaches an existing cluster by address or scheduler file. Skipped when Dask is not installed
(CI installs it with the test extra)."""
from __future__ import annotations

import json
import os
import signal
import threading
import time

import numpy as np
import pandas as pd
import pytest

import rom2fmu.ensemble as ens
from rom2fmu.cli import main
from rom2fmu.ensemble.cluster import executor_for
from testkit.trees import binary_tree

distributed = pytest.importorskip("distributed")

SAME = 1e-12


@pytest.fixture(scope="module")
def client():
    """The cluster ``--scheduler local --workers 2`` starts: 2 worker processes, one thread each."""
    with executor_for("local", workers=2, chunks=8) as c:
        yield c


def config(pts: int = 101) -> dict:
    return binary_tree(3, outlets="mixed", stenosis=0.02, seed=3, pts_per_cycle=pts, cycles=2)


def rows(n: int) -> pd.DataFrame:
    rng = np.random.default_rng(8)
    return pd.DataFrame({"RCR_*.Rd": 6000.0 * rng.lognormal(0, 0.3, n), "INFLOW.scale": rng.uniform(0.8, 1.2, n)})


def same(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b) / (1.0 + np.abs(b))))


def test_dask_gives_the_rows_of_this_process(client):
    table = rows(6)
    table.loc[4, "INFLOW.scale"] = np.nan
    here = ens.ensemble(config(), table, chunk_size=2)
    there = ens.ensemble(config(), table, chunk_size=3, executor=client)
    assert there.errors == here.errors and there.failed == [4]
    ok = [0, 1, 2, 3, 5]
    assert same(there.summaries[ok], here.summaries[ok]) <= SAME


def test_a_worker_killed_mid_run_loses_no_row(client, tmp_path):
    """A worker is killed (SIGKILL) while it runs a chunk: Dask reruns that chunk elsewhere and
    every row ends in the dataset, equal to a run in this process."""
    cfg, table = config(pts=1001), rows(12)
    killed: dict[str, int] = {}

    def kill_a_busy_worker():
        pids = client.run(os.getpid)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not killed:
            busy = [w for w, tasks in client.processing().items() if tasks and w in pids]
            if busy and list(tmp_path.glob("run/part-*.parquet")):  # mid-run: one chunk is back, others run
                os.kill(pids[busy[0]], signal.SIGKILL)
                killed[busy[0]] = pids[busy[0]]
            time.sleep(0.05)

    killer = threading.Thread(target=kill_a_busy_worker)
    killer.start()
    result = ens.ensemble(cfg, table, chunk_size=2, executor=client, dataset=tmp_path / "run")
    killer.join()
    assert killed, "no worker was busy to kill"
    assert result.errors == [None] * 12
    back = pd.read_parquet(tmp_path / "run").sort_values("row")
    assert list(back["row"]) == list(range(12))
    here = ens.ensemble(cfg, table, chunk_size=2)
    assert same(back[result.columns].to_numpy(), here.summaries) <= SAME
    client.wait_for_workers(2, timeout=60)  # the nanny restarts the killed worker for the next test
    assert set(client.run(os.getpid).values()).isdisjoint(killed.values())


def test_the_command_reaches_a_cluster_by_address_and_by_file(client, tmp_path):
    net = tmp_path / "net.json"
    net.write_text(json.dumps(config()))
    args = ["ensemble", str(net), "--vary", "RCR_*.Rd=lognormal(0,0.2)", "-n", "4", "--seed", "2", "--chunk-size", "2",
            "--quiet"]
    assert main([*args, "--scheduler", client.scheduler.address, "-o", str(tmp_path / "a")]) == 0
    # the file `dask scheduler --scheduler-file` writes; by hand, since Client.write_scheduler_file dumps the whole
    # scheduler_info, which JSON refuses once a worker has been restarted (tuple keys in its metrics)
    (tmp_path / "scheduler.json").write_text(json.dumps({"type": "Scheduler", "address": client.scheduler.address}))
    assert main([*args, "--scheduler-file", str(tmp_path / "scheduler.json"), "-o", str(tmp_path / "b.parquet")]) == 0
    assert main([*args, "--scheduler", "none", "-o", str(tmp_path / "c.parquet")]) == 0
    a = pd.read_parquet(tmp_path / "a").sort_values("row").reset_index(drop=True)
    b, c = pd.read_parquet(tmp_path / "b.parquet"), pd.read_parquet(tmp_path / "c.parquet")
    pd.testing.assert_frame_equal(a, c)
    pd.testing.assert_frame_equal(b, c)


def test_the_default_local_cluster_starts_only_for_more_than_one_chunk(client):
    with executor_for("local", workers=2, chunks=1) as none, executor_for("none") as also_none:
        assert none is None and also_none is None
    assert isinstance(client, distributed.Client)
    workers = client.scheduler_info()["workers"].values()
    assert len(workers) == 2 and all(w["nthreads"] == 1 for w in workers)
    assert set(client.run(lambda: os.environ.get("OMP_NUM_THREADS")).values()) == {"1"}


def test_a_scheduler_that_does_not_answer_exits_2_and_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("rom2fmu.ensemble.cluster.CONNECT_TIMEOUT_S", 2)
    net = tmp_path / "net.json"
    net.write_text(json.dumps(config()))
    out = tmp_path / "run"
    status = main(["ensemble", str(net), "--vary", "RCR_*.Rd=lognormal(0,0.2)", "-n", "4", "--chunk-size", "2",
                   "--scheduler", "tcp://127.0.0.1:9", "-o", str(out), "--quiet"])
    assert status == 2
    assert "--scheduler tcp://127.0.0.1:9: no Dask scheduler answered" in capsys.readouterr().err
    assert not out.exists()
