"""The local runner with threads: every batch comes back once, with the numbers of one thread,
and a cell that raises is still isolated and reported."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.experiments.sweeps.dataset import Dataset
from macroswarm.experiments.sweeps.grid import Experiment, ExperimentError
from macroswarm.experiments.sweeps.runners import LocalRunner
from macroswarm.experiments.sweeps.sweep import run_sweep

BASE = {"size": 3, "step": 40.0, "radius": 60.0, "record_every": 2.0}


def _sorted(folder):
    t = Dataset(folder).timeseries()  # a pyarrow Table (pandas is not a test dependency)
    return t.sort_by([("cell", "ascending"), ("seed", "ascending"), ("time", "ascending")])


def test_two_threads_give_the_numbers_of_one(tmp_path):
    exp = Experiment(
        "v-shape", grid={"opening": [60.0, 90.0, 120.0]}, seeds=2, duration=8.0, base=BASE
    )
    two = run_sweep(exp, tmp_path / "two", runner=LocalRunner(threads=2))
    one = run_sweep(exp, tmp_path / "one", runner=LocalRunner(threads=1))
    assert two["batches"] == one["batches"] == 3 and two["done"] == 3 and not two["failed"]
    a, b = _sorted(tmp_path / "two"), _sorted(tmp_path / "one")
    for col in ("slot_error", "in_slot", "arm_angle"):
        np.testing.assert_array_equal(a[col].to_numpy(), b[col].to_numpy())


def test_a_raising_cell_is_isolated_with_threads(tmp_path, flaky_scenario):
    exp = Experiment(flaky_scenario, grid={"x": [1.0, 2.0, 3.0, 4.0]}, seeds=2, duration=3.0)
    s = run_sweep(exp, tmp_path / "d", runner=LocalRunner(threads=2))
    keys = {c.params["x"]: c.key for c in exp.cells()}
    assert s["done"] == 2 and set(s["failed"]) == {keys[3.0], keys[4.0]}


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_bad_thread_counts_are_refused(bad):
    with pytest.raises(ExperimentError, match="threads"):
        LocalRunner(threads=bad)


def test_a_second_batch_of_a_program_waits_for_the_first_to_compile(monkeypatch):
    # with two threads, [A, A', B]: A and B start together; A' (the same compiled program as
    # A) starts once A is done, and then reuses A's program instead of compiling it again
    import threading
    import time

    from macroswarm.experiments.sweeps import runners
    from macroswarm.experiments.sweeps.batching import BatchSpec, CellRun

    log, lock = [], threading.Lock()
    release = {name: threading.Event() for name in ("a1", "a2", "b")}

    def fake(spec):
        name = spec.cells[0].key
        with lock:
            log.append(("start", name))
        release[name].wait(5.0)
        return {"hash": spec.hash}

    monkeypatch.setattr(runners, "run_batch", fake)

    def spec(name, program):
        return BatchSpec("v-shape", (CellRun(name, {}, (0,)),), 1.0, "jax", program=program)

    r = LocalRunner(threads=2)
    for s in (spec("a1", "A"), spec("a2", "A"), spec("b", "B")):
        r.submit(s)
    got = []
    consumer = threading.Thread(target=lambda: got.extend(x[0].cells[0].key for x in r.results()))
    consumer.start()

    def wait_for(n):
        t0 = time.monotonic()
        while len(log) < n and time.monotonic() - t0 < 5.0:
            time.sleep(0.01)
        return list(log)

    assert wait_for(2) == [("start", "a1"), ("start", "b")]  # not a2 while A compiles
    time.sleep(0.2)
    assert len(log) == 2
    release["a1"].set()
    assert wait_for(3)[2] == ("start", "a2")  # A is ready: its second batch starts
    release["a2"].set()
    release["b"].set()
    consumer.join(5.0)
    assert sorted(got) == ["a1", "a2", "b"]
    # every queued batch of a program being compiled: still one starts (no thread idle)
    q = runners.collections.deque([spec("x", "X"), spec("y", "X")])
    compiling = runners.collections.Counter({"X": 1})
    assert runners.next_batch(q, compiling, set()).cells[0].key == "x" and len(q) == 1


def test_worker_processes_give_the_numbers_of_threads(tmp_path):
    # batches in two spawned worker processes (pinned to a core each when there are two):
    # the same datasets as in threads, and each batch reports its own compilation time. A
    # Vicsek flock of 9 (the program is incidental, and compiles in about half the V's time):
    # alpha is captured by the program (two programs), noise is per replica (each program's
    # noise-free batch joins its noisy one)
    pytest.importorskip("jax")
    exp = Experiment(
        "vicsek",
        grid={"alpha": [0.3, 0.6], "noise": [0.0, 2.0]},
        seeds=2,
        duration=6.0,
        base={"rows": 3, "cols": 3, "record_every": 2.0},
        backend="jax",
    )
    seen = []
    runner = LocalRunner(threads=2, processes=True)
    results = runner.results

    def spy():
        for spec, res, err in results():
            seen.append((spec.program, res["compile_s"] if res else None, err))
            yield spec, res, err

    runner.results = spy
    procs = run_sweep(exp, tmp_path / "procs", runner=runner, max_replicas=2)
    threads = run_sweep(exp, tmp_path / "threads", runner=LocalRunner(threads=2), max_replicas=2)
    assert procs["done"] == threads["done"] == 4 and not procs["failed"]
    assert [e for _, _, e in seen] == [None] * 4
    assert all(c > 0 for p, c, _ in seen if [q for q, _, _ in seen].count(p) == 1)
    a, b = _sorted(tmp_path / "procs"), _sorted(tmp_path / "threads")
    for col in ("order", "spread", "nearest", "min_distance"):
        np.testing.assert_array_equal(a[col].to_numpy(), b[col].to_numpy())


def test_closing_worker_processes_mid_batch_stops_them_at_once():
    # an interrupted run (Ctrl-C, SIGTERM) closes the runner with a batch still running: its
    # worker is terminated, not waited for
    import threading
    import time

    pytest.importorskip("jax")
    from macroswarm.experiments.sweeps.batching import BatchSpec, CellRun

    exp = Experiment("v-shape", grid=[{}], seeds=2, duration=3000.0, base=BASE, backend="jax")
    c = exp.cells()[0]
    runner = LocalRunner(threads=2, processes=True)
    runner.submit(BatchSpec("v-shape", (CellRun(c.key, c.params, (0, 1)),), 3000.0, "jax"))
    consumer = threading.Thread(target=lambda: list(runner.results()), daemon=True)
    consumer.start()
    t0 = time.monotonic()
    while not runner._running and time.monotonic() - t0 < 30.0:
        time.sleep(0.05)
    time.sleep(1.0)
    procs = list(runner._pool._processes.values())
    assert procs and not next(iter(runner._running)).done()
    t0 = time.monotonic()
    runner.close()
    assert time.monotonic() - t0 < 15.0  # (the batch alone runs for minutes)
    while any(p.is_alive() for p in procs) and time.monotonic() - t0 < 20.0:
        time.sleep(0.1)  # (a killed process is gone once the kernel has reaped it)
    assert not any(p.is_alive() for p in procs)
    consumer.join(5.0)


def test_a_batch_on_a_runner_thread_is_one_group(tmp_path, monkeypatch):
    # the runner already runs batches side by side: a batch it runs on a thread does not split
    # its replicas into groups of its own (macroswarm.sim.world.groups); on the main thread it does
    pytest.importorskip("jax")
    from macroswarm.sim.driver import chunks
    from macroswarm.sim.world.groups import group_count

    seen = []
    real = chunks._chunk

    def counting(spec, size):
        seen.append(spec.b)
        return real(spec, size)

    monkeypatch.setattr(chunks, "_chunk", counting)
    base = {"rows": 3, "cols": 3, "record_every": 2.0}  # (loss cells merge into one batch)
    exp = Experiment(
        "vicsek", grid={"loss": [0.0, 0.2]}, seeds=2, duration=4.0, base=base, backend="jax"
    )
    run_sweep(exp, tmp_path / "threads", runner=LocalRunner(threads=2))
    assert seen and set(seen) == {4}  # one batch of the 2 cells x 2 seeds, whole
    seen.clear()
    run_sweep(exp, tmp_path / "main", runner=LocalRunner(threads=1))
    assert set(seen) == {4 // group_count(4, None)}
