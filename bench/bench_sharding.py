"""One run over 1, 2, 4, … JAX devices (``Simulation(shard=...)``): steady ticks/s and µs per
device-tick of a moving swarm, both shard modes, against the unsharded run.

The swarm: the ``vicsek`` scenario's program on a jittered square lattice of N devices (as
bench/bench_moving.py), B replicas, range 20 m (about 12 devices in range); cells search above
512 devices. For every device count D (powers of two up to what JAX has, and the total) and
mode — ``none`` (one device, the reference), ``replicas`` (B split over D) and ``devices`` (N
split over D) — a first run of ``ticks`` ticks (compilation included) and ``--repeat`` more
(steady); reported: the best steady wall as ticks/s and µs per device-tick (wall / (B · N ·
ticks)), the speed-up over ``none``, the first-call seconds, and whether the final positions
equal the unsharded run's bit for bit. A mode whose axis D does not divide is skipped.

On a GPU machine (every GPU JAX sees)::

    python bench/bench_sharding.py --n 100000 --replicas 8 --ticks 100 \
        --out bench/results/sharding-gpu.json

On CPU, as host devices (the count is fixed before JAX starts; they share the cores, so this
shows that it works, not a speed-up)::

    nice python bench/bench_sharding.py --host-devices 4 --n 1024 --replicas 4 --ticks 20
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any


def build(n: int, b: int, shard: str | None, d: int, search: str | None) -> Any:
    """The Vicsek swarm of about ``n`` devices, ``b`` replicas (``bench_moving.py``'s),
    sharded over ``d`` devices."""
    from bench_moving import build as vicsek

    return vicsek("vicsek", n, b).replace(
        threads=1,
        neighbour_search=search,
        shard=shard,
        shard_devices=None if shard is None else d,
    )


def measure(sim: Any, ticks: int, repeat: int) -> tuple[float, float, Any]:
    """``(first s, best steady s, final positions)`` of runs of ``ticks`` ticks."""
    import numpy as np

    dur = ticks * sim.dt
    t0 = time.perf_counter()
    sim.run(dur, record_every=dur, chunk=1)
    first = time.perf_counter() - t0
    best, pos = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = sim.run(dur, record_every=dur, chunk=1)
        best = min(best, time.perf_counter() - t0)
        pos = np.asarray(r.positions[-1])
    return first, best, pos


def counts(total: int, wanted: list[int] | None) -> list[int]:
    if wanted:
        return [d for d in wanted if d <= total]
    out, d = [], 1
    while d <= total:
        out.append(d)
        d *= 2
    return out if out[-1] == total else [*out, total]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=4096, help="devices of the swarm (about)")
    ap.add_argument("--replicas", type=int, default=8)
    ap.add_argument("--ticks", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=2, help="steady runs (the best is kept)")
    ap.add_argument("--devices", type=int, nargs="+", default=None, help="default 1, 2, 4, …")
    ap.add_argument("--modes", nargs="+", default=["replicas", "devices"])
    ap.add_argument("--search", choices=["dense", "cells"], default=None)
    ap.add_argument("--host-devices", type=int, default=0, help="CPU: this many host devices")
    ap.add_argument("--out", default=None, help="write the rows as JSON here")
    a = ap.parse_args()
    if a.host_devices:  # (before JAX starts)
        os.environ["XLA_FLAGS"] = (
            os.environ.get("XLA_FLAGS", "")
            + f" --xla_force_host_platform_device_count={a.host_devices}"
        )
        os.environ["JAX_PLATFORMS"] = "cpu"
    import jax
    import numpy as np

    devs = jax.devices()
    print(f"JAX {jax.__version__}: {len(devs)} × {devs[0].device_kind} ({devs[0].platform})")
    ref = build(a.n, a.replicas, None, 1, a.search)
    n, b = ref.n, ref.replicas
    first, best, want = measure(ref, a.ticks, a.repeat)
    base = best
    rows: list[dict[str, Any]] = []

    def add(mode: str, d: int, first: float, best: float, same: bool | None) -> None:
        r = {
            "mode": mode,
            "devices": d,
            "n": n,
            "b": b,
            "ticks": a.ticks,
            "ticks_per_s": a.ticks / best,
            "us_per_device_tick": 1e6 * best / (n * b * a.ticks),
            "speedup": base / best,
            "first_call_s": first,
            "identical": same,
        }
        rows.append(r)
        print(
            f"{mode:9s} D={d:<3d} {r['ticks_per_s']:9.2f} ticks/s "
            f"{r['us_per_device_tick']:8.4f} us/dev-tick ×{r['speedup']:.2f} "
            f"first {first:.1f} s identical={same}",
            flush=True,
        )

    add("none", 1, first, best, True)
    for d in counts(len(devs), a.devices):
        for mode in a.modes:
            if (b if mode == "replicas" else n) % d:
                print(f"{mode:9s} D={d:<3d} skipped: {'B' if mode == 'replicas' else 'N'} % D")
                continue
            sim = build(a.n, a.replicas, mode, d, a.search)
            f, s, pos = measure(sim, a.ticks, a.repeat)
            add(mode, d, f, s, bool(np.array_equal(pos, want)))
    print()
    print(f"N = {n}, B = {b}, {a.ticks} ticks, {len(devs)} × {devs[0].device_kind}")
    print()
    print("| mode | devices | ticks/s | µs per device-tick | speed-up | first call, s | same |")
    print("|---|---:|---:|---:|---:|---:|---|")
    for r in rows:
        print(
            f"| {r['mode']} | {r['devices']} | {r['ticks_per_s']:.2f} | "
            f"{r['us_per_device_tick']:.4f} | {r['speedup']:.2f} | {r['first_call_s']:.1f} | "
            f"{'yes' if r['identical'] else 'no'} |"
        )
    if a.out:
        Path(a.out).write_text(
            json.dumps(
                {
                    "command": " ".join([Path(sys.executable).name, *sys.argv]),
                    "machine": f"{platform.machine()}, {os.cpu_count()} CPUs",
                    "jax": jax.__version__,
                    "devices": [str(d) for d in devs],
                    "rows": rows,
                },
                indent=1,
            )
        )


if __name__ == "__main__":
    main()
