"""Peak memory of a streamed run (``Simulation.run(out=...)``) against its duration.

A streamed run keeps only one chunk of samples in memory (at most ``CHUNK_BYTES``), so its peak
resident memory must not grow with the simulated duration. Each case runs in a fresh Python
process (``subprocess``) that reports its own peak RSS (``resource.getrusage``): the same
swarm (a 7×7 lattice moving at constant velocity with a gradient, every sample recorded) for a
short and a 100× longer duration.

Usage::

    python bench/bench_memory.py                      # 400 s vs 40 000 s, JAX, B = 8
    python bench/bench_memory.py --backend numpy --durations 200 2000

Prints a markdown table and writes ``bench/results/memory.md``.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"

CHILD = r"""
import json, resource, sys, tempfile, time
from pathlib import Path
from macroswarm.core import mid, vec
from macroswarm.lib import gradient
from macroswarm.sim import Simulation, deployments

duration, backend, replicas = float(sys.argv[1]), sys.argv[2], int(sys.argv[3])
sim = Simulation(
    lambda: {"velocity": vec(0.5, 0.2, 0.0), "d": gradient(mid() == 0)},
    deployments.grid((0, 0), (900, 900), step=150, jitter=12.5),
    replicas=replicas, radius=200.0, backend=backend,
)
t0 = time.perf_counter()
with tempfile.TemporaryDirectory() as tmp:
    r = sim.run(duration, record=("d", "velocity"), out=Path(tmp) / "run")
    size = (Path(tmp) / "run" / "samples.parquet").stat().st_size
wall = time.perf_counter() - t0
peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"peak_mb": peak_kb / 1024, "wall_s": wall, "samples": len(r.times),
                  "parquet_mb": size / 2**20}))
"""


def measure(duration: float, backend: str, replicas: int) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(duration), backend, str(replicas)],
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backend", default="jax", choices=("numpy", "jax"))
    ap.add_argument("--replicas", type=int, default=8)
    ap.add_argument("--durations", type=float, nargs="+", default=[400.0, 40_000.0])
    args = ap.parse_args()
    rows = []
    for d in args.durations:
        m = measure(d, args.backend, args.replicas)
        rows.append({"duration_s": d, **m})
        print(f"{d:>9g} s: peak RSS {m['peak_mb']:.0f} MB, {m['samples']} samples, "
              f"{m['parquet_mb']:.1f} MB of Parquet, {m['wall_s']:.1f} s", flush=True)  # fmt: skip
    lines = [
        f"# Streamed-run memory ({time.strftime('%Y-%m-%d')}, {platform.machine()}, "
        f"{args.backend}, B = {args.replicas}, N = 49, every sample recorded)",
        "",
        "| simulated s | samples | Parquet MB | peak RSS MB | wall s |",
        "|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['duration_s']:g} | {r['samples']} | {r['parquet_mb']:.1f} | "
            f"{r['peak_mb']:.0f} | {r['wall_s']:.1f} |"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "memory.md").write_text(text)


if __name__ == "__main__":
    main()
