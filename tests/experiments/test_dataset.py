"""The dataset: tidy tables, resumability, refusal of another experiment, corrupt files."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from macroswarm.experiments.sweeps.dataset import Dataset, DatasetError
from macroswarm.experiments.sweeps.grid import Experiment
from macroswarm.experiments.sweeps.sweep import run_sweep

BASE = {"record_every": 5.0}


def _exp(**kw):
    args = {
        "scenario": "v-shape",
        "grid": {"loss": [0.0, 0.2], "opening": [60.0, 120.0]},
        "seeds": 2,
        "duration": 20.0,
        "base": BASE,
    }
    args.update(kw)
    return Experiment(**args)


def test_tidy_tables(tmp_path):
    exp = _exp(keep_traces=[{"loss": 0.0, "opening": 60.0}])
    s = run_sweep(exp, tmp_path / "d")
    assert s["done"] == 4 and s["batches"] == 2 and s["failed"] == {}
    ds = Dataset(tmp_path / "d")
    ts = ds.timeseries()
    assert ts.num_rows == 4 * 2 * 4  # cells x seeds x samples
    assert {"cell", "seed", "time", "loss", "opening", "slot_error"} <= set(ts.column_names)
    cells = ds.cells()
    assert cells.num_rows == 8 and set(cells.column("status").to_pylist()) == {"done"}
    assert "spacing" in cells.column_names  # every parameter, not only the grid's
    pairs = set(
        zip(cells.column("cell").to_pylist(), cells.column("seed").to_pylist(), strict=True)
    )
    assert pairs == set(
        zip(ts.column("cell").to_pylist(), ts.column("seed").to_pylist(), strict=True)
    )
    tr = ds.trace(exp.cells()[0].key)
    assert tr.num_rows == 2 * 4 * 49 and list(ds.folder.glob("traces/*.parquet")) != []
    # the whole folder of parts reads as one table (pyarrow dataset, as pandas does)
    assert pq.read_table(tmp_path / "d" / "timeseries").num_rows == ts.num_rows


def test_interrupted_run_resumes_with_the_rest_only_and_equals_an_uninterrupted_one(tmp_path):
    exp = _exp()

    def stop(spec, result):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(exp, tmp_path / "cut", on_batch=stop)
    ds = Dataset(tmp_path / "cut")
    assert len(ds.parts()) == 1  # one whole part, nothing half-written
    assert not list((tmp_path / "cut").rglob("*.partial"))
    status = ds.cells().column("status").to_pylist()
    assert status.count("done") == 4 and status.count("pending") == 4
    s = run_sweep(exp, tmp_path / "cut")
    assert s["skipped"] == 2 and s["batches"] == 1 and s["done"] == 4
    run_sweep(exp, tmp_path / "full")
    assert Dataset(tmp_path / "cut").timeseries().equals(Dataset(tmp_path / "full").timeseries())
    again = run_sweep(exp, tmp_path / "full")  # re-running the same experiment: nothing to do
    assert again["batches"] == 0 and again["skipped"] == 4


def test_another_experiments_folder_is_refused(tmp_path):
    run_sweep(_exp(grid={"loss": [0.0]}, seeds=1), tmp_path / "d")
    before = sorted(p.name for p in (tmp_path / "d").rglob("*"))
    with pytest.raises(DatasetError, match="holds another experiment.*--resume"):
        run_sweep(_exp(grid={"loss": [0.1]}, seeds=1), tmp_path / "d")
    assert sorted(p.name for p in (tmp_path / "d").rglob("*")) == before
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "notes.txt").write_text("mine")
    with pytest.raises(DatasetError, match="not an experiment dataset"):
        run_sweep(_exp(seeds=1), tmp_path / "junk")


def test_corrupt_or_incompatible_datasets_name_the_file(tmp_path):
    exp = _exp(grid={"loss": [0.0]}, seeds=1)
    run_sweep(exp, tmp_path / "d")
    meta = tmp_path / "d" / "experiment.json"
    good = meta.read_text()
    meta.write_text("{ not json")
    with pytest.raises(DatasetError, match="experiment.json.*corrupt"):
        run_sweep(exp, tmp_path / "d")
    m = json.loads(good)
    m["format"] = 99
    meta.write_text(json.dumps(m))
    with pytest.raises(DatasetError, match="format 99"):
        Dataset(tmp_path / "d").experiment()
    meta.write_text(good)
    part = Dataset(tmp_path / "d").parts()[0]
    part.write_bytes(b"PAR1 garbage")
    with pytest.raises(DatasetError, match=part.name):
        run_sweep(exp, tmp_path / "d")


def test_a_cell_that_raises_is_reported_and_the_others_are_kept(tmp_path, flaky_scenario):
    exp = Experiment(flaky_scenario, grid={"x": [1.0, 2.0, 3.0, 4.0]}, seeds=2, duration=3.0)
    s = run_sweep(exp, tmp_path / "d")
    keys = {c.params["x"]: c.key for c in exp.cells()}
    assert s["done"] == 2
    assert set(s["failed"]) == {keys[3.0], keys[4.0]}
    assert "x = 3 is broken on purpose" in s["failed"][keys[3.0]]
    ds = Dataset(tmp_path / "d")
    assert ds.read_errors() == s["failed"]
    ts = ds.timeseries()
    assert set(ts.column("x").to_pylist()) == {1.0, 2.0}
    st = dict(
        zip(
            ds.cells().column("x").to_pylist(), ds.cells().column("status").to_pylist(), strict=True
        )
    )
    assert st == {1.0: "done", 2.0: "done", 3.0: "failed", 4.0: "failed"}
    np.testing.assert_allclose(ts.column("spread").to_numpy(), 0.5)  # the kept cells are right


def test_sigterm_leaves_whole_parts_and_resume_finishes(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "t"
    argv = [
        sys.executable,
        "-m",
        "macroswarm.experiments.sweeps.cli",
        "sweep",
        "v-shape",
        "--grid",
        "loss=0,0.1,0.2,0.3",
        "--set",
        "record_every=5",
        "--seeds",
        "2",
        "--duration",
        "100",
        "--max-replicas",
        "2",
        "--out",
        str(out),
    ]
    proc = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env={**os.environ}
    )
    deadline = time.time() + 120
    while time.time() < deadline and not list((out / "timeseries").glob("[!.]*.parquet")):
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err.decode()
    assert b"macroswarm: terminated (SIGTERM); the finished batches are kept" in err
    assert b"--resume" in err
    ds = Dataset(out)
    done_before = len(ds.parts())
    assert 1 <= done_before < 4
    assert not list(out.rglob("*.partial"))
    for p in ds.parts():
        pq.read_table(p)  # every part left is whole
    s = run_sweep(Experiment.from_dict(ds.read_meta()["definition"]), out)
    assert s["skipped"] == done_before and s["done"] == 4
