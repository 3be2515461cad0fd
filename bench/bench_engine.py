"""Engine throughput: device-rounds per second on fixed grids (issue 2's benchmark).

Programs: (a) ``gradient`` from one corner; (b) ``branch`` + ``G`` + ``C`` + ``S``. Grids of
N = 49, 1 000, 10 000, 100 000 devices (8 neighbours each) and B = 80 replicas of N = 49, on
numpy and on JAX (the whole run one jitted ``lax.scan``; compile time excluded and reported
separately). Prints a markdown table and writes it to ``bench/results/engine.md``.

Usage: ``python bench/bench_engine.py [--quick]``
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from macroswarm.core import branch, mid
from macroswarm.lib import C, G, S, gradient
from macroswarm.sim import Network


def prog_gradient():
    return gradient(mid() == 0)


def prog_mixed():
    leaders = S(4.0)
    d = gradient(leaders)
    return branch(
        d < 3.0,
        lambda: C(d, "sum", 1.0),
        lambda: G(leaders, 0.0, lambda v: v + 1.0),
    )


PROGRAMS = {"gradient": prog_gradient, "branch+G+C+S": prog_mixed}
SIZES = [
    ("7x7", 7, 7, 1),
    ("~1k", 32, 32, 1),
    ("~10k", 100, 100, 1),
    ("~100k", 316, 316, 1),
    ("80 x 7x7", 7, 7, 80),
]


def measure(net: Network, program, backend: str, budget_s: float) -> tuple[float, float, int]:
    """(device-rounds/s, compile_s, rounds): time runs until ``budget_s`` has been spent."""
    b, n = net.shape
    rounds = 4
    t0 = time.perf_counter()
    net.run(program, rounds, backend=backend)  # warm-up (compiles on JAX)
    first = time.perf_counter() - t0
    while True:
        if backend == "jax":
            net.run(program, rounds, backend=backend)  # compile this length outside the timing
        t0 = time.perf_counter()
        net.run(program, rounds, backend=backend)
        dt = time.perf_counter() - t0
        if dt > budget_s or rounds >= 20000:
            break
        rounds = int(rounds * max(2.0, min(10.0, budget_s / max(dt, 1e-6))))
    return b * n * rounds / dt, first, rounds


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="smaller budget, skip N=100k on numpy")
    args = ap.parse_args()
    budget = 0.3 if args.quick else 1.0
    rows = []
    for label, r, c, reps in SIZES:
        net = Network.grid(r, c, replicas=reps)
        for pname, prog in PROGRAMS.items():
            for backend in ("numpy", "jax"):
                if args.quick and label == "~100k" and backend == "numpy":
                    continue
                rate, first, rounds = measure(net, prog, backend, budget)
                rows.append(
                    dict(
                        size=label,
                        B=reps,
                        N=r * c,
                        program=pname,
                        backend=backend,
                        rate=rate,
                        us_per_device_round=1e6 / rate,
                        rounds=rounds,
                        first_call_s=first,
                    )
                )
                print(
                    f"{label:9s} {pname:13s} {backend:5s} {rate / 1e6:9.2f} M dev-rounds/s",
                    flush=True,
                )
    lines = [
        "| devices | program | backend | M device-rounds/s | µs / device-round | first call s |",
        "|---|---|---|---:|---:|---:|",
    ]
    for x in rows:
        lines.append(
            f"| {x['size']} (B={x['B']}, N={x['N']}) | {x['program']} | {x['backend']} | "
            f"{x['rate'] / 1e6:.2f} | {x['us_per_device_round']:.3f} | "
            f"{x['first_call_s']:.2f} |"
        )
    by = {(x["size"], x["program"], x["backend"]): x["rate"] for x in rows}
    lines.append("")
    for pname in PROGRAMS:
        for backend in ("numpy", "jax"):
            s = by[("80 x 7x7", pname, backend)] / by[("7x7", pname, backend)]
            lines.append(
                f"- B=80×49 vs B=1×49, {pname}, {backend}: {s:.1f}× faster per device-round"
            )
    host = f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores"
    text = f"# Engine benchmark ({time.strftime('%Y-%m-%d')}, {host})\n\n" + "\n".join(lines) + "\n"
    print(text)
    out = Path(__file__).parent / "results"
    out.mkdir(exist_ok=True)
    tmp = out / "engine.md.tmp"
    tmp.write_text(text)
    tmp.replace(out / "engine.md")
    (out / "engine.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
