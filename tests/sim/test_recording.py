"""Recording: in-memory samples, Parquet streaming in chunks, save/load round trips, config."""

from __future__ import annotations

import json
import os

import numpy as np
import pyarrow.parquet as pq
import pytest

from macroswarm.core import mid, nbr_range, random_direction, rep, vec
from macroswarm.experiments.runs.run import final_metrics
from macroswarm.lib import gradient
from macroswarm.sim import Failures, Schedule, Simulation, SimulationResult
from macroswarm.sim.recording.metric_file import MetricsFile, last_values
from macroswarm.sim.world import deployments


def program():
    d = gradient(mid() == 0)
    count = rep(0, lambda c: c + 1)
    pair = vec(1.0, 2.0)[:2] * d.map(lambda a: a[..., None])
    return {
        "velocity": random_direction() * 0.5,
        "d": d,
        "far": nbr_range().max() > 5.0,
        "count": count,
        "pair": pair,
    }


def make() -> Simulation:
    return Simulation(
        program,
        deployments.grid((0, 0), (30, 30), step=10, jitter=1.0),
        replicas=3,
        seed=7,
        radius=12.0,
        schedule=Schedule.periodic(1.0),
        loss=0.2,
        noise=0.5,
        failures=Failures(0.25, at=6.0),
    )


METRICS = {
    "mean_x": lambda f, xp: f.positions[..., 0].mean(axis=1),
    "alive": lambda f, xp: f.alive.sum(axis=1),
    "maxd": lambda f, xp: xp.where(f.alive, f.outputs["d"], 0.0).max(axis=1),
}
RECORD = ("d", "far", "count", "pair", "velocity", "position")


def same(a: SimulationResult, b: SimulationResult) -> None:
    assert np.array_equal(a.times, b.times)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.alive, b.alive)
    assert np.array_equal(a.initial_positions, b.initial_positions)
    assert a.outputs.keys() == b.outputs.keys()
    for k in a.outputs:
        assert a.outputs[k].dtype == b.outputs[k].dtype, k
        assert np.array_equal(a.outputs[k], b.outputs[k]), k
    assert a.metrics.keys() == b.metrics.keys()
    for k in a.metrics:
        assert a.metrics[k].dtype == b.metrics[k].dtype, k
        assert np.array_equal(a.metrics[k], b.metrics[k]), k


def test_streamed_parquet_equals_the_in_memory_run_and_loads_back(tmp_path) -> None:
    mem = make().run(12.0, record_every=2.0, record=RECORD, metrics=METRICS)
    assert mem.positions.shape == (6, 3, 16, 3) and mem.outputs["pair"].shape == (6, 3, 16, 2)
    assert mem.outputs["far"].dtype == bool and mem.outputs["count"].dtype == np.int64
    assert np.array_equal(mem.metrics["alive"][-1], [12, 12, 12])  # 25 % of 16 failed at 6 s
    out = tmp_path / "run"
    streamed = make().run(12.0, record_every=2.0, record=RECORD, metrics=METRICS, out=out, chunk=4)
    files = sorted(os.listdir(out))
    assert files == [
        "config.json",
        "initial.parquet",
        "metrics.parquet",
        "outcome.json",
        "samples.parquet",
    ]
    assert pq.ParquetFile(out / "samples.parquet").num_row_groups == 2  # chunks of 4 + 2
    same(mem, streamed)  # the streamed result reads its arrays from the Parquet file
    same(mem, SimulationResult.load(out))
    cols = pq.read_schema(out / "samples.parquet").names
    assert cols[:7] == ["time", "replica", "device", "alive", "x", "y", "z"]
    assert {"pair[0]", "pair[1]", "velocity_x", "position_z", "far"} <= set(cols)


def test_streamed_metrics_are_written_per_chunk_and_read_lazily(tmp_path) -> None:
    mem = make().run(12.0, record_every=2.0, record=("d",), metrics=METRICS)
    out = tmp_path / "run"
    streamed = make().run(12.0, record_every=2.0, record=("d",), metrics=METRICS, out=out, chunk=2)
    assert isinstance(streamed.metrics, MetricsFile) and not streamed.metrics._read  # lazy
    meta = pq.ParquetFile(out / "metrics.parquet").metadata
    assert meta.num_row_groups == 3  # one row group per chunk of 2 samples
    assert [meta.row_group(g).num_rows for g in range(3)] == [2 * 3] * 3  # 2 samples × B = 3
    assert pq.read_schema(out / "metrics.parquet").names == ["time", "replica", *METRICS]
    final = last_values(streamed.metrics)
    assert not streamed.metrics._read  # the final values come from the last row group only
    for k, v in mem.metrics.items():
        assert final[k].dtype == v.dtype and np.array_equal(final[k], v[-1]), k
        assert streamed.metrics[k].dtype == v.dtype, k
        assert np.array_equal(streamed.metrics[k], v), k  # exact
    assert final_metrics(streamed.metrics) == final_metrics(mem.metrics)
    copy = streamed.save(tmp_path / "copy")  # a streamed result saved elsewhere: files copied
    same(mem, SimulationResult.load(copy))
    assert pq.ParquetFile(copy / "metrics.parquet").metadata.num_row_groups == 3


def test_final_metrics_of_a_file_whose_row_groups_split_a_sample(tmp_path) -> None:
    import pyarrow as pa

    t, b = 4, 3
    v = np.arange(t * b, dtype=float)
    cols = {"time": np.repeat(np.arange(t), b), "replica": np.tile(np.arange(b), t), "m": v}
    pq.write_table(pa.table(cols), tmp_path / "metrics.parquet", row_group_size=5)  # 5, 5, 2
    mf = MetricsFile(tmp_path / "metrics.parquet", t, b)
    assert pq.ParquetFile(mf.path).num_row_groups == 3 and list(mf) == ["m"]
    assert np.array_equal(mf.last()["m"], [9.0, 10.0, 11.0])
    assert np.array_equal(mf["m"], v.reshape(t, b))
    with pytest.raises(KeyError, match=r"no metric 'speed' in '.*metrics\.parquet'; it has: m"):
        mf["speed"]
    assert mf.get("speed") is None and "speed" not in mf  # the Mapping protocol still holds


def test_on_chunk_gets_every_recorded_chunk(tmp_path) -> None:
    parts: list[dict] = []
    r = make().run(12.0, record_every=2.0, record=RECORD, metrics=METRICS, chunk=4,
                   on_chunk=parts.append, out=tmp_path / "run")  # fmt: skip
    assert [len(p["times"]) for p in parts] == [4, 2]
    assert np.array_equal(np.concatenate([p["times"] for p in parts]), r.times)
    assert np.array_equal(np.concatenate([p["positions"] for p in parts]), r.positions)
    assert np.array_equal(np.concatenate([p["alive"] for p in parts]), r.alive)
    for k in RECORD:
        assert np.array_equal(np.concatenate([p["outputs"][k] for p in parts]), r.outputs[k])
    for k in METRICS:
        assert np.array_equal(np.concatenate([p["metrics"][k] for p in parts]), r.metrics[k])


def test_save_writes_the_resolved_configuration_next_to_the_results(tmp_path) -> None:
    r = make().run(4.0, record=("d",))
    folder = r.save(tmp_path / "saved")
    cfg = json.loads((folder / "config.json").read_text())
    assert cfg["replicas"] == 3 and cfg["devices"] == 16 and cfg["seeds"] == [7, 8, 9]
    assert cfg["loss"] == [0.2] * 3 and cfg["schedule"]["kind"] == "periodic"
    assert cfg["deployment"]["kind"] == "grid" and cfg["deployment"]["jitter"] == [1.0, 1.0]
    assert cfg["failures"][0]["count"] == [4, 4, 4] and cfg["duration"] == 4.0
    assert cfg["recording"]["outputs"]["d"] == {"shape": [], "dtype": "float64"}
    assert cfg["program"] == "test_recording:program" and "stats" not in cfg
    outcome = json.loads((folder / "outcome.json").read_text())
    assert outcome["stats"]["rounds"] == r.stats["rounds"] and "neighbours" in outcome
    assert SimulationResult.load(folder).outcome == outcome
    same(r, SimulationResult.load(folder))
    assert not any(p.name.endswith(".partial") for p in folder.iterdir())


def test_output_folder_errors(tmp_path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ValueError, match="cannot create the output folder"):
        make().run(2.0, out=blocker / "sub")
    with pytest.raises(ValueError, match="not a simulation result"):
        SimulationResult.load(tmp_path)
    with pytest.raises(ValueError, match="record_every"):
        make().run(4.0, record_every=3.0)
