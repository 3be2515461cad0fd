"""Benchmark of the sweeps: one Simulation (one compilation) for many cells vs cell by cell.

The paper's V-shape block (49 drones, 7×7 jittered lattice, 200 m range, 5.5 m/s) over
D ∈ {0, 0.1, 0.2, 0.4, 0.7} × P ∈ {0, 1, 5, 10} m (20 cells) × S seeds, ``--duration``
simulated seconds, samples every 10 s, through
:func:`macroswarm.experiments.sweeps.sweep.run_sweep`:

* **shared**: the default planning — the 20 cells differ only in per-replica values, so they
  run as ONE Simulation of B = 20·S replicas (one JAX compilation);
* **cell by cell**: ``share=False`` — one Simulation (one compilation) per cell. Only
  ``--sample-cells`` of the 20 cells are run and the time is scaled to 20 (said in the table).

JAX's persistent compilation cache is off (each compilation is paid). Usage::

    python bench/bench_sweep.py                      # JAX, 4 seeds, 400 s (a few minutes)
    python bench/bench_sweep.py --backend numpy --duration 100

Writes ``bench/results/sweep.md`` and ``bench/results/sweep.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import tempfile
import time
from pathlib import Path

from macroswarm.experiments.sweeps.grid import Experiment
from macroswarm.experiments.sweeps.sweep import run_sweep

RESULTS = Path(__file__).resolve().parent / "results"
D = [0.0, 0.1, 0.2, 0.4, 0.7]
P = [0.0, 1.0, 5.0, 10.0]


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--backend", default="jax", choices=("numpy", "jax"))
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--duration", type=float, default=400.0)
    ap.add_argument("--sample-cells", type=int, default=3)
    args = ap.parse_args()
    os.environ.setdefault("MACROSWARM_JAX_CACHE", "off")

    base = {"record_every": 10.0}
    grid = {"loss": D, "noise": P}
    exp = Experiment(
        "v-shape",
        grid=grid,
        seeds=args.seeds,
        duration=args.duration,
        base=base,
        backend=args.backend,
        name="bench",
    )
    cells = len(exp.cells())
    tmp = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        s = run_sweep(exp, tmp / "shared")
        shared, shared_cpu = time.perf_counter() - t0, time.process_time() - c0
        assert s["done"] == cells and s["batches"] == 1, s
        rss_shared = _rss_mb()

        sample = exp.cells()[: args.sample_cells]
        sub = Experiment(
            "v-shape",
            grid=[c.overrides for c in sample],
            seeds=args.seeds,
            duration=args.duration,
            base=base,
            backend=args.backend,
            name="bench",
        )
        t0, c0 = time.perf_counter(), time.process_time()
        s2 = run_sweep(sub, tmp / "alone", share=False)
        alone, alone_cpu = time.perf_counter() - t0, time.process_time() - c0
        assert s2["batches"] == len(sample), s2
        alone_all = alone / len(sample) * cells
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    runs = cells * args.seeds
    rounds = runs * 49 * args.duration
    row = {
        "backend": args.backend,
        "cells": cells,
        "seeds": args.seeds,
        "runs": runs,
        "duration_s": args.duration,
        "shared_wall_s": round(shared, 2),
        "shared_device_rounds_per_s": round(rounds / shared),
        "cell_by_cell_wall_s_measured": round(alone, 2),
        "cell_by_cell_cells_measured": len(sample),
        "cell_by_cell_wall_s_for_all": round(alone_all, 1),
        "speedup": round(alone_all / shared, 2),
        "shared_cpu_s": round(shared_cpu, 1),
        "cell_by_cell_cpu_s_for_all": round(alone_cpu / len(sample) * cells, 1),
        "peak_rss_mb": round(rss_shared, 1),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores",
    }
    print(json.dumps(row, indent=2))
    RESULTS.mkdir(exist_ok=True)
    js = RESULTS / "sweep.json"
    old = json.loads(js.read_text()) if js.exists() else {}
    old[args.backend] = row
    js.write_text(json.dumps(old, indent=2) + "\n")
    lines = [
        "# Sweeps: one Simulation for many cells vs cell by cell",
        "",
        "V-shape, 49 drones, D (5 values) x P (4 values) = 20 cells; written by "
        "`bench/bench_sweep.py`. Cell-by-cell time measured on a few cells and scaled to 20.",
        "",
        "| backend | runs (cells x seeds) | simulated s | shared: wall s | shared: device-rounds/s"
        " | cell by cell: wall s (20 cells) | speedup | CPU s shared / cell by cell"
        " | peak RSS MB |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in old.values():
        lines.append(
            f"| {r['backend']} | {r['runs']} ({r['cells']} x {r['seeds']}) | {r['duration_s']:g} "
            f"| {r['shared_wall_s']} | {r['shared_device_rounds_per_s']:,} "
            f"| {r['cell_by_cell_wall_s_for_all']} (measured {r['cell_by_cell_wall_s_measured']} "
            f"on {r['cell_by_cell_cells_measured']}) | {r['speedup']}x "
            f"| {r.get('shared_cpu_s', '-')} / {r.get('cell_by_cell_cpu_s_for_all', '-')} "
            f"| {r['peak_rss_mb']} |"
        )
    lines += [
        "",
        f"Machine: {row['machine']}, shared with other jobs while measured (wall times include "
        "waiting for the CPU; the CPU column is this process's own time).",
    ]
    (RESULTS / "sweep.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
