"""The Dask runner: a real LocalCluster gives the in-process dataset; a killed worker's batch
is redone; an unreachable scheduler fails fast, naming the address."""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest

pytest.importorskip("dask.distributed")

from macroswarm.experiments.sweeps import runners
from macroswarm.experiments.sweeps.batching import plan, run_batch
from macroswarm.experiments.sweeps.dataset import Dataset
from macroswarm.experiments.sweeps.grid import Experiment, ExperimentError
from macroswarm.experiments.sweeps.runners import DaskRunner
from macroswarm.experiments.sweeps.sweep import run_sweep


@pytest.fixture(scope="module")
def cluster_runner():
    r = DaskRunner(workers=2)
    yield r
    r.close()


class _Keep:
    """A runner wrapper that the sweep may close without closing the shared cluster."""

    def __init__(self, inner):
        self.inner = inner
        self.on_start = None

    def submit(self, spec):
        self.inner.submit(spec)

    def results(self):
        return self.inner.results()

    def close(self):
        pass


def test_local_cluster_of_two_processes_gives_the_in_process_dataset(tmp_path, cluster_runner):
    exp = Experiment(
        "v-shape",
        grid={"loss": [0.0, 0.3], "opening": [60.0, 120.0]},
        seeds=2,
        duration=20.0,
        base={"record_every": 5.0},
    )
    s = run_sweep(exp, tmp_path / "dask", runner=_Keep(cluster_runner))
    assert s["done"] == 4 and s["batches"] == 2
    workers = cluster_runner.client.scheduler_info()["workers"]
    assert len(workers) == 2 and all(w["nthreads"] == 1 for w in workers.values())
    run_sweep(exp, tmp_path / "local")
    a, b = Dataset(tmp_path / "dask").timeseries(), Dataset(tmp_path / "local").timeseries()
    assert a.equals(b)


def test_a_killed_workers_batch_is_redone(cluster_runner):
    exp = Experiment(
        "v-shape", grid={"loss": [0.1]}, seeds=2, duration=100.0, base={"record_every": 5.0}
    )
    (spec,), _ = plan(exp)
    client = cluster_runner.client
    pids = client.run(os.getpid)  # worker address -> its process id
    killed = []

    def kill_when_running():
        deadline = time.time() + 60
        while time.time() < deadline and not killed:
            for addr, keys in client.processing().items():
                if keys:
                    os.kill(pids[addr], signal.SIGKILL)
                    killed.append(addr)
                    return
            time.sleep(0.05)

    th = threading.Thread(target=kill_when_running)
    th.start()
    cluster_runner.submit(spec)
    ((got_spec, result, error),) = list(cluster_runner.results())
    th.join()
    assert killed, "the batch never started on a worker"
    assert error is None and got_spec == spec
    ref = run_batch(spec)
    key = spec.cells[0].key
    for m, v in ref["cells"][key]["metrics"].items():
        np.testing.assert_array_equal(result["cells"][key]["metrics"][m], v)


def test_an_unreachable_scheduler_fails_fast_naming_the_address(monkeypatch):
    monkeypatch.setattr(runners, "CONNECT_TIMEOUT", 2.0)
    t0 = time.perf_counter()
    with pytest.raises(ExperimentError, match=r"tcp://127\.0\.0\.1:9.*within 2 s"):
        DaskRunner(scheduler="tcp://127.0.0.1:9")
    assert time.perf_counter() - t0 < 10.0


def test_workers_and_scheduler_together_are_refused():
    with pytest.raises(ExperimentError, match="either --workers"):
        DaskRunner(workers=2, scheduler="tcp://127.0.0.1:8786")
