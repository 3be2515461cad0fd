"""A moving swarm's cost per device-tick on JAX (issue 36, item 1): N = 10³ … 10⁶.

Programs:

* ``vicsek``: the ``vicsek`` scenario's program (``rep(brownian(), v ->
  normalize(vicsek(v, one hop, 0.3, 0.1))) · 1 m/s``) on a jittered square lattice of N
  devices (step 10 m, ±2 m), range :data:`RADIUS` (about 12 devices in range);
* ``formation``: the ``v-shape-large`` scenario at ``n = N``;
* ``rescue``: the ``rescue`` scenario (its own deployment and size).

For every (program, N): a JAX ``Simulation`` (``--search``: its neighbour search, default the
simulator's own: dense up to 512 devices, else verlet or cells), a first run of
``ticks`` ticks (compilation included) and two more of the same length (steady); reported: µs
per device-tick (the best steady wall / (N · ticks), and the same of the process CPU time),
ticks/s, first-call seconds, the peak resident memory of the process (``ru_maxrss``, GB) and
the neighbour capacity K (first and grown). One process per row (``--row``), so the peak
memory is the row's own.

Usage::

    nice python bench/bench_moving.py --programs vicsek --sizes 1000 10000 100000 1000000 \
        --label after --out bench/results/moving.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"


RADIUS = 20.0
"""The Vicsek swarm's range, m: on a lattice of step 10 m, about 12 devices in range."""


def build(program: str, n: int, b: int, seed: int = 0, search: str | None = None) -> Any:
    """The Simulation of ``program`` at about ``n`` devices, ``b`` replicas (JAX), with the
    neighbour search ``search`` (None: the simulator's default). ``program``: ``vicsek``,
    ``formation``, ``rescue`` (module docstring) or any scenario's name, built at ``n = n``
    where it has that parameter."""
    from macroswarm.scenarios import get

    if program == "vicsek":
        from macroswarm.scenarios.swarm_vicsek import program_of
        from macroswarm.sim import Simulation
        from macroswarm.sim.world import deployments
        from macroswarm.swarm import OneHopNeighbourhood

        side = max(1, int(round(np.sqrt(n))))
        end = ((side - 1) * 10.0, (-(-n // side) - 1) * 10.0)
        return Simulation(
            program_of(OneHopNeighbourhood(), 0.3, 0.1, 1.0),
            deployments.grid((0.0, 0.0), end, 10.0, 2.0),
            replicas=b,
            seed=seed,
            radius=RADIUS,
            max_speed=1.0,
            backend="jax",
            neighbour_search=search,
        )
    sc = get({"formation": "v-shape-large"}.get(program, program))
    sized = program != "rescue" and "n" in sc.params  # (the rescue keeps its own size)
    p = sc.resolve({"n": n} if sized else {})
    p.update(replicas=b, seed=seed, backend="jax")
    sim = sc.build(p)[0]
    return sim if search is None else sim.replace(neighbour_search=search)


def timed_runs(sim: Any, ticks: int, runs: int = 2) -> tuple[float, list[float], list[float]]:
    """Seconds of a first run of ``ticks`` ticks (compilation included), then the wall and the
    process CPU seconds of ``runs`` more (steady): ``(first, walls, cpus)``."""
    dur = ticks * sim.dt
    t0 = time.perf_counter()
    sim.run(dur, record_every=dur, chunk=1)
    first = time.perf_counter() - t0
    walls, cpus = [], []
    for _ in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        sim.run(dur, record_every=dur, chunk=1)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return first, walls, cpus


def row(program: str, n: int, b: int, ticks: int, search: str | None = None) -> dict[str, Any]:
    """One measured row (run in its own process by :func:`main`)."""
    from macroswarm.core.backend import get as backend
    from macroswarm.engine.jax_cache import use_jax_cache

    backend("jax")
    use_jax_cache()
    sim = build(program, n, b, search=search)
    plan0 = sim._first_plan()  # the plan at the initial positions (the runs may grow K)
    first, steady, cpu = timed_runs(sim, ticks)
    best = min(steady)
    return {
        "program": program,
        "n": sim.n,
        "b": b,
        "ticks": ticks,
        "us_per_device_tick": 1e6 * best / (sim.n * b * ticks),
        # process CPU time (every thread of XLA's CPU client): the steadier number on a
        # shared machine (with several threads busy it can exceed the wall time)
        "cpu_us_per_device_tick": 1e6 * min(cpu) / (sim.n * b * ticks),
        "ticks_per_s": ticks / best,
        "first_call_s": first,
        "steady_s": steady,
        "peak_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20,
        "method": plan0.method,
        "capacity_first": int(plan0.capacity),
        "capacity": int(sim._first_plan().capacity),  # K the runs ended with (grown)
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--programs", nargs="+", default=["vicsek"])
    ap.add_argument("--sizes", nargs="+", type=int, default=[1000, 10000, 100000, 1000000])
    ap.add_argument("--replicas", type=int, default=1)
    ap.add_argument("--ticks", type=int, default=0, help="0: 20 at 1e6, 40 below, 100 below 1e4")
    ap.add_argument("--label", default="")
    ap.add_argument(
        "--search", default=None, help="the neighbour search (dense/cells/verlet; default: auto)"
    )
    ap.add_argument("--out", default=None)
    ap.add_argument("--row", nargs=2, default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.row:
        ticks = a.ticks
        print(json.dumps(row(a.row[0], int(a.row[1]), a.replicas, ticks, a.search)))
        return
    rows = []
    for prog in a.programs:
        for n in a.sizes:
            ticks = a.ticks or (100 if n < 10_000 else 40 if n < 1_000_000 else 20)
            cmd = [sys.executable, __file__, "--row", prog, str(n), "--ticks", str(ticks)]
            cmd += ["--replicas", str(a.replicas)]
            cmd += ["--search", a.search] if a.search else []
            out = subprocess.run(cmd, capture_output=True, text=True)
            if out.returncode:
                print(out.stderr[-2000:], file=sys.stderr)
                continue
            r = json.loads(out.stdout.strip().splitlines()[-1]) | {"label": a.label}
            rows.append(r)
            print(
                f"{a.label:8s} {prog:10s} N={r['n']:>8d} {r['us_per_device_tick']:.3f} us/dev-tick "
                f"(CPU {r['cpu_us_per_device_tick']:.3f}) "
                f"{r['ticks_per_s']:.2f} ticks/s first {r['first_call_s']:.1f} s "
                f"peak {r['peak_gb']:.2f} GB K={r['capacity']}",
                flush=True,
            )
    if a.out:
        path = Path(a.out)
        old = json.loads(path.read_text()) if path.exists() else {"rows": []}
        if not isinstance(old, dict) or not isinstance(old.get("rows"), list):
            sys.exit(f"{path} is not this script's table (no 'rows' list): not overwritten")
        old["rows"] += rows
        old["machine"] = f"{platform.machine()}, {os.cpu_count()} CPUs, {platform.python_version()}"
        tmp = path.with_suffix(path.suffix + ".tmp")  # (never a half-written file)
        tmp.write_text(json.dumps(old, indent=1))
        tmp.replace(path)


if __name__ == "__main__":
    main()
