"""Sweeps planned together share batches across experiments, each dataset getting its cells,
with the same numbers as sweeps run alone; a batch's neighbour capacity can be given."""

from __future__ import annotations

import numpy as np
import pyarrow.compute as pc
import pytest

from macroswarm.experiments.sweeps.batching import plan, run_batch
from macroswarm.experiments.sweeps.dataset import Dataset
from macroswarm.experiments.sweeps.grid import Experiment
from macroswarm.experiments.sweeps.sweep import SweepJob, run_sweep, run_sweeps

BASE = {"size": 3, "step": 40.0, "radius": 60.0, "record_every": 2.0, "failure_at": 4.0}


def _exp(grid, **kw):
    return Experiment("v-shape", grid=grid, seeds=2, duration=8.0, base=BASE, **kw)


def _table(folder):
    t = Dataset(folder).timeseries()  # a pyarrow Table (pandas is not a test dependency)
    return t.sort_by([("cell", "ascending"), ("seed", "ascending"), ("time", "ascending")])


def test_same_structure_sweeps_share_one_batch_and_match_alone(tmp_path):
    dp = _exp({"loss": [0.0, 0.3], "noise": [0.0, 2.0]}, keep_traces=[{"loss": 0.0}])
    k = _exp({"failure_fraction": [0.2, 0.4]})
    batches = []
    out = run_sweeps(
        [SweepJob(dp, tmp_path / "dp"), SweepJob(k, tmp_path / "k")],
        on_batch=lambda spec, res: batches.append(spec.replicas),
    )
    assert batches == [12]  # 4 + 2 cells x 2 seeds: one Simulation
    assert [s["done"] for s in out] == [4, 2] and not out[0]["failed"] and not out[1]["failed"]
    assert [s["batches"] for s in out] == [1, 1] and all(s["wall_s"] >= 0 for s in out)
    run_sweep(dp, tmp_path / "dp-alone")
    run_sweep(k, tmp_path / "k-alone")
    for name in ("dp", "k"):
        a, b = _table(tmp_path / name), _table(tmp_path / f"{name}-alone")
        assert a.column_names == b.column_names and len(a) == len(b)
        for col in ("slot_error", "in_slot", "arm_angle"):
            np.testing.assert_array_equal(a[col].to_numpy(), b[col].to_numpy(), err_msg=name)
    assert len(list((tmp_path / "dp" / "traces").glob("*.parquet"))) == 2
    assert not (tmp_path / "k" / "traces").exists()
    again = run_sweeps([SweepJob(dp, tmp_path / "dp"), SweepJob(k, tmp_path / "k")])
    assert [s["batches"] for s in again] == [0, 0] and [s["skipped"] for s in again] == [4, 2]


def test_the_same_cell_in_two_sweeps_runs_once_for_both(tmp_path):
    a = _exp({"loss": [0.0, 0.3]})
    b = _exp([{"loss": 0.3}, {"noise": 2.0}])
    reps = []
    run_sweeps(
        [SweepJob(a, tmp_path / "a"), SweepJob(b, tmp_path / "b")],
        on_batch=lambda spec, res: reps.append(spec.replicas),
    )
    assert reps == [6]  # 3 distinct cells x 2 seeds
    ta, tb = _table(tmp_path / "a"), _table(tmp_path / "b")
    shared = set(ta["cell"].to_pylist()) & set(tb["cell"].to_pylist())
    assert len(shared) == 1
    key = shared.pop()
    np.testing.assert_array_equal(
        ta.filter(pc.equal(ta["cell"], key))["slot_error"].to_numpy(),
        tb.filter(pc.equal(tb["cell"], key))["slot_error"].to_numpy(),
    )


def test_different_structures_do_not_share():
    a = _exp({"loss": [0.0]})
    b = _exp({"size": [4]})  # another N
    from macroswarm.experiments.sweeps.batching import plan_jobs

    planned, errors = plan_jobs([(a, a.cells(), None), (b, b.cells(), None)])
    assert len(planned) == 2 and errors == [{}, {}]
    assert [owners for _, owners in planned] == [
        {a.cells()[0].key: [0]},
        {b.cells()[0].key: [1]},
    ]


def test_capacity_all_starts_with_every_device_and_keeps_the_numbers():
    pytest.importorskip("jax")
    exp = _exp({"loss": [0.0, 0.3]}, backend="jax")
    (grown,), _ = plan(exp)
    (full,), _ = plan(exp, capacity="all")
    assert full.capacity == "all" and full.hash != grown.hash
    a, b = run_batch(grown), run_batch(full)
    for key, cell in a["cells"].items():
        for m, v in cell["metrics"].items():
            np.testing.assert_allclose(v, b["cells"][key]["metrics"][m], rtol=0, atol=1e-9)
