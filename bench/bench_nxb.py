"""Mid-size swarms × many replicas (issue 36, item 6): agent-steps/s of a moving Vicsek swarm
over N × B on JAX, and the first call's time with a cold and with a warm persistent
compilation cache.

Each (N, B) is measured by ``bench/bench_moving.py``'s row (its own process: a first run of
``ticks`` ticks, compilation included, then the best of two steady runs), twice: first with an
empty cache folder (``first, cold``: tracing + compiling + running), then again with the
folder the first process filled (``first, warm``: what a user's second session pays).
Agent-steps/s = N · B · ticks / the best steady wall time.

Usage::

    nice python bench/bench_nxb.py --sizes 16 64 256 1024 4096 16384 --replicas 1 64 512 \
        --max-agents 2100000
    # writes bench/results/nxb.md and .json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def measure(n: int, b: int, ticks: int, cache: str) -> dict:
    env = {**os.environ, "MACROSWARM_JAX_CACHE": cache}
    cmd = [sys.executable, str(HERE / "bench_moving.py"), "--row", "vicsek", str(n)]
    cmd += ["--ticks", str(ticks), "--replicas", str(b)]
    out = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if out.returncode:
        raise RuntimeError(out.stderr[-2000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", type=int, default=[16, 64, 256, 1024, 4096, 16384])
    ap.add_argument("--replicas", nargs="+", type=int, default=[1, 64, 512])
    ap.add_argument("--max-agents", type=int, default=2_100_000, help="skip N·B above this")
    ap.add_argument(
        "--ticks", type=int, default=0, help="0: 4e6 / (N·B) ticks, clipped to [20, 2000]"
    )
    ap.add_argument("--out", default=str(HERE / "results" / "nxb"))
    a = ap.parse_args()
    rows = []
    for b in a.replicas:
        for n in a.sizes:
            if n * b > a.max_agents:
                continue
            ticks = a.ticks or int(min(2000, max(20, 4_000_000 // (n * b))))
            with tempfile.TemporaryDirectory() as cache:
                cold = measure(n, b, ticks, cache)
                warm = measure(n, b, ticks, cache)
            r = {
                "n": cold["n"],
                "b": b,
                "ticks": ticks,
                "us_per_device_tick": min(cold["us_per_device_tick"], warm["us_per_device_tick"]),
                "first_cold_s": cold["first_call_s"],
                "first_warm_s": warm["first_call_s"],
                "method": cold["method"],
                "capacity": [cold["capacity_first"], cold["capacity"]],
                "peak_gb": max(cold["peak_gb"], warm["peak_gb"]),
            }
            r["agent_steps_per_s"] = 1e6 / r["us_per_device_tick"]
            rows.append(r)
            print(
                f"N={r['n']:>6d} B={b:>4d} {r['agent_steps_per_s'] / 1e6:8.2f} M agent-steps/s "
                f"first {r['first_cold_s']:.1f} s cold, {r['first_warm_s']:.1f} s warm "
                f"({r['method']}, K {r['capacity'][0]}->{r['capacity'][1]})",
                flush=True,
            )
    machine = f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"
    out = Path(a.out)
    lines = [
        "# A moving Vicsek swarm over N × B on JAX (`bench/bench_nxb.py`, issue 36 item 6)",
        "",
        f"Machine: {machine}. Command: `nice python bench/bench_nxb.py "
        + " ".join(sys.argv[1:])
        + "`.",
        "",
        "| N | B | ticks | M agent-steps/s | µs / device-tick | first call, cold cache, s "
        "| first call, warm cache, s | search | K first → grown | peak GB |",
        "|---:|---:|---:|---:|---:|---:|---:|---|---|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['n']} | {r['b']} | {r['ticks']} | {r['agent_steps_per_s'] / 1e6:.2f} "
            f"| {r['us_per_device_tick']:.3f} | {r['first_cold_s']:.1f} | {r['first_warm_s']:.1f} "
            f"| {r['method']} | {r['capacity'][0]} → {r['capacity'][1]} | {r['peak_gb']:.2f} |"
        )
    for suffix, text in ((".md", "\n".join(lines) + "\n"), (".json", json.dumps(rows, indent=1))):
        path = out.with_suffix(suffix)
        tmp = path.with_suffix(suffix + ".tmp")
        tmp.write_text(text)
        tmp.replace(path)
    print(f"wrote {out}.md / .json")


if __name__ == "__main__":
    main()
