"""On JAX, one compilation serves every cell of a batch."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("jax")

from macroswarm.experiments.sweeps.dataset import Dataset
from macroswarm.experiments.sweeps.grid import Experiment
from macroswarm.experiments.sweeps.sweep import run_sweep
from macroswarm.sim.driver import chunks
from macroswarm.sim.world.groups import group_count


def test_one_compilation_serves_many_cells_and_matches_numpy(tmp_path, monkeypatch):
    compiled = []
    real = chunks._chunk  # builds the jitted chunk: called once per compilation (cache miss)

    def counting(spec, size):
        compiled.append(spec.b)
        return real(spec, size)

    monkeypatch.setattr(chunks, "_chunk", counting)
    grid = {"loss": [0.0, 0.2, 0.5], "noise": [0.0, 1.0]}
    base = {"rows": 3, "cols": 3, "record_every": 2.0}
    jx = Experiment("vicsek", grid=grid, seeds=2, duration=10.0, base=base, backend="jax")
    s = run_sweep(jx, tmp_path / "jax")
    assert s["done"] == 6 and s["batches"] == 1 and s["replicas"] == 12
    # one program of 6 cells x 2 seeds, compiled once (for one group of the replicas: the
    # groups run at once, macroswarm.sim.world.groups)
    assert compiled == [12 // group_count(12, None)]
    npx = Experiment("vicsek", grid=grid, seeds=2, duration=10.0, base=base)
    run_sweep(npx, tmp_path / "np")
    a, b = Dataset(tmp_path / "jax").timeseries(), Dataset(tmp_path / "np").timeseries()
    assert a.column("cell").to_pylist() == b.column("cell").to_pylist()
    for m in ("order", "spread", "nearest"):
        np.testing.assert_allclose(a.column(m).to_numpy(), b.column(m).to_numpy(), atol=1e-7)
