"""Device runtime on loopback (issue 12's benchmark): N device processes over Zenoh.

A 5 x 5 grid (step 1 m, range 1.5 m: up to 8 neighbours) of device processes runs
``macroswarm.runtime.demo:gradient_broadcast`` at a target rate (default 10 rounds/s) for a
while; from the devices' round logs it reports the achieved rounds/s per device, the per-hop
latency (a neighbour's publication → this device's next round that reads it) median and p99,
the bytes per message (header + tag + payload) and the CPU per device. Writes the table to
``bench/results/runtime.md`` (and ``runtime.json``).

Usage: ``nice python bench/bench_runtime.py [--devices 25] [--rate 10] [--seconds 20]``
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import time
from pathlib import Path
from tempfile import TemporaryDirectory

import numpy as np

from macroswarm.runtime.local import device_command, endpoints, spawn, stop_all
from macroswarm.runtime.log import read_all

PROGRAM = "macroswarm.runtime.demo:gradient_broadcast"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--devices", type=int, default=25)
    ap.add_argument("--rate", type=float, default=10.0, help="target rounds/s per device")
    ap.add_argument("--seconds", type=float, default=20.0, help="measured seconds")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results"))
    a = ap.parse_args()
    side = int(np.ceil(np.sqrt(a.devices)))
    pos = [(i % side, i // side) for i in range(a.devices)]
    with TemporaryDirectory() as tmp:
        logs = Path(tmp) / "logs"
        eps = endpoints(a.devices)
        procs = []
        try:
            for i in range(a.devices):
                args = ["--program", PROGRAM, "--position", f"{pos[i][0]},{pos[i][1]}",
                        "--range", "1.5", "--period", str(1.0 / a.rate), "--log", str(logs),
                        "--parent-pid", str(os.getpid())]  # fmt: skip
                cmd = device_command(i, eps, args)
                procs.append(spawn(cmd, "bench-key-0123456789abcdef", subprocess.DEVNULL))
            deadline = time.monotonic() + 180
            while len(list(logs.glob("*.jsonl"))) < a.devices and time.monotonic() < deadline:
                time.sleep(0.2)
            time.sleep(2.0)  # let every peer connect
            t0 = time.time()
            time.sleep(a.seconds)
            t1 = time.time()
        finally:
            stop_all(procs)
        recs = read_all(logs)
    rates, cpu, lat, size = [], [], [], []
    for rs in recs.values():
        w = [r for r in rs if t0 <= r["wall"] <= t1]
        if len(w) < 2:
            rates.append(0.0)
            continue
        span = w[-1]["wall"] - w[0]["wall"]
        rates.append((len(w) - 1) / span)
        cpu.append((w[-1]["cpu"] - w[0]["cpu"]) / span)
        lat += [x for r in w for x in r["latency"]]
        size += [r["bytes"] for r in w]
    lat_ms = np.array(lat) * 1e3
    res = {
        "devices": a.devices,
        "target_rate": a.rate,
        "seconds": a.seconds,
        "rounds_per_s_mean": float(np.mean(rates)),
        "rounds_per_s_min": float(np.min(rates)),
        "hop_latency_ms_median": float(np.median(lat_ms)) if lat else None,
        "hop_latency_ms_p99": float(np.percentile(lat_ms, 99)) if lat else None,
        "bytes_per_message": float(np.mean(size)) if size else None,
        "cpu_per_device_percent": 100 * float(np.mean(cpu)) if cpu else None,
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_version()}",
    }
    table = "\n".join(
        [
            f"# Device runtime: {a.devices} processes on loopback (Zenoh peer), "
            f"{a.rate:g} rounds/s target, {a.seconds:g} s",
            "",
            "| measure | value |",
            "|---|---|",
            f"| achieved rounds/s per device (mean / min) | {res['rounds_per_s_mean']:.2f} / "
            f"{res['rounds_per_s_min']:.2f} |",
            f"| per-hop latency, publish → neighbour's next round: median | "
            f"{res['hop_latency_ms_median']:.1f} ms |",
            f"| per-hop latency p99 | {res['hop_latency_ms_p99']:.1f} ms |",
            f"| bytes per message (magic+flags 5 + tag 32 + header 72 + payload) | "
            f"{res['bytes_per_message']:.0f} |",
            f"| CPU per device (one core = 100 %) | {res['cpu_per_device_percent']:.1f} % |",
            "",
            f"Machine: {res['machine']} (shared with other jobs); program {PROGRAM}, "
            f"{side} x {side} grid, range 1.5 m. The latency includes the wait for the "
            "receiver's next round (half a period on average).",
            "",
        ]
    )
    print(table)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "runtime.md").write_text(table)
    (out / "runtime.json").write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
