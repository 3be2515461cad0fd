"""Device runtime on loopback (issues 12 and 39): N device processes over Zenoh, shared key vs
per-device identities, and how many messages a device can check per second.

A 5 x 5 grid (step 1 m, range 1.5 m: up to 8 neighbours) of device processes runs
``macroswarm.runtime.demo:gradient_broadcast`` at a target rate (default 10 rounds/s) for a
while, once with the shared swarm key (HMAC-SHA256) and once with a credential per device
(Ed25519, one authority); from the devices' round logs it reports, per mode, the achieved
rounds/s per device, the per-hop latency (a neighbour's publication → this device's next round
that reads it) median and p99, the bytes per message and the CPU per device. Then the
single-thread check rates of :mod:`bench_identity`. Writes ``bench/results/runtime.md`` and
``runtime.json``.

Usage: ``nice python bench/bench_runtime.py [--devices 25] [--rate 10] [--seconds 10]
[--modes shared,identities]``
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path
from tempfile import TemporaryDirectory
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_identity import table as verify_table  # noqa: E402
from bench_identity import verify_rates  # noqa: E402

from macroswarm.runtime.local import device_command, endpoints, spawn, stop_all  # noqa: E402
from macroswarm.runtime.log import read_all  # noqa: E402

PROGRAM = "macroswarm.runtime.demo:gradient_broadcast"


def measure(devices: int, rate: float, seconds: float, identities: bool) -> dict[str, Any]:
    """Run the swarm once; the measures of its logs over ``seconds`` after every device runs."""
    from macroswarm.runtime.authority import PUBLIC, AuthorityDir

    side = int(np.ceil(np.sqrt(devices)))
    pos = [(i % side, i // side) for i in range(devices)]
    with TemporaryDirectory() as tmp:
        logs = Path(tmp) / "logs"
        eps = endpoints(devices)
        procs = []
        creds = []
        if identities:
            ca = AuthorityDir.init(Path(tmp) / "ca")
            creds = [str(ca.issue(i)[1]) for i in range(devices)]
        t_start = time.monotonic()
        try:
            for i in range(devices):
                args = ["--program", PROGRAM, "--position", f"{pos[i][0]},{pos[i][1]}",
                        "--range", "1.5", "--period", str(1.0 / rate), "--log", str(logs),
                        "--parent-pid", str(os.getpid())]  # fmt: skip
                if identities:
                    args += ["--credential", creds[i], "--authority", str(ca.folder / PUBLIC)]
                cmd = device_command(i, eps, args)
                key = None if identities else "bench-key-0123456789abcdef"
                procs.append(spawn(cmd, key, subprocess.DEVNULL))
            deadline = time.monotonic() + 300
            while len(list(logs.glob("*.jsonl"))) < devices and time.monotonic() < deadline:
                time.sleep(0.2)
            startup = time.monotonic() - t_start
            time.sleep(2.0)  # let every peer connect
            t0 = time.time()
            time.sleep(seconds)
            t1 = time.time()
        finally:
            stop_all(procs)
        recs = read_all(logs)
    rates, cpu, lat, size, checked, far = [], [], [], [], [], []
    skip = {"far", "revocations"}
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
        c0, c1, n = w[0]["counters"], w[-1]["counters"], len(w) - 1
        checked.append(sum(c1[k] - c0[k] for k in c1 if k not in skip | {"rounds"}) / n)
        far.append((c1["far"] - c0["far"]) / n)
    lat_ms = np.array(lat) * 1e3
    return {
        "mode": "identities (Ed25519)" if identities else "shared key (HMAC-SHA256)",
        "devices_logging": len(recs),
        "startup_s": startup,
        "rounds_per_s_mean": float(np.mean(rates)),
        "rounds_per_s_min": float(np.min(rates)),
        "hop_latency_ms_median": float(np.median(lat_ms)) if lat else None,
        "hop_latency_ms_p99": float(np.percentile(lat_ms, 99)) if lat else None,
        "bytes_per_message": float(np.mean(size)) if size else None,
        "cpu_per_device_percent": 100 * float(np.mean(cpu)) if cpu else None,
        "checked_per_round": float(np.mean(checked)) if checked else None,
        "far_per_round": float(np.mean(far)) if far else None,
    }


def _load() -> str:
    try:
        return " / ".join(f"{x:.1f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--devices", type=int, default=25)
    ap.add_argument("--rate", type=float, default=10.0, help="target rounds/s per device")
    ap.add_argument("--seconds", type=float, default=10.0, help="measured seconds per mode")
    ap.add_argument("--modes", default="shared,identities")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results"))
    a = ap.parse_args()
    load_before = _load()
    runs = [
        measure(a.devices, a.rate, a.seconds, mode == "identities") for mode in a.modes.split(",")
    ]
    load_after = _load()
    verify = verify_rates(4000, 5)
    res = {
        "command": "nice python bench/bench_runtime.py " + shlex.join(sys.argv[1:]),
        "devices": a.devices,
        "target_rate": a.rate,
        "seconds": a.seconds,
        "runs": runs,
        "verify": verify,
        "load_average_before": load_before,
        "load_average_after": load_after,
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_version()}",
    }

    def share(per_s: float) -> str:
        return f"{100 * 80 / per_s:.2f} %"

    def cell(r: dict[str, Any], k: str, fmt: str) -> str:
        return "n/a" if r[k] is None else format(r[k], fmt)

    head = "| measure | " + " | ".join(r["mode"] for r in runs) + " |"
    rows = [
        ("achieved rounds/s per device (mean)", "rounds_per_s_mean", ".2f"),
        ("achieved rounds/s per device (min)", "rounds_per_s_min", ".2f"),
        ("per-hop latency (publish → neighbour's next round) median, ms", "hop_latency_ms_median",
         ".1f"),
        ("per-hop latency p99, ms", "hop_latency_ms_p99", ".1f"),
        ("bytes per message", "bytes_per_message", ".0f"),
        ("CPU per device (one core = 100 %)", "cpu_per_device_percent", ".1f"),
        ("messages checked per device per round", "checked_per_round", ".1f"),
        ("messages skipped unchecked (`far`) per device per round", "far_per_round", ".1f"),
        ("start-up of the processes, s", "startup_s", ".1f"),
    ]  # fmt: skip
    lines = [
        f"# Device runtime: {a.devices} processes on loopback (Zenoh peer), {a.rate:g} rounds/s "
        f"target, {a.seconds:g} s per mode",
        "",
        f"Command: `{res['command']}`",
        "",
        head,
        "|---|" + "---|" * len(runs),
    ]
    lines += [
        f"| {label} | " + " | ".join(cell(r, k, f) for r in runs) + " |" for label, k, f in rows
    ]
    lines += [
        "",
        f"Machine: {res['machine']}, **shared with other jobs** (load average 1 / 5 / 15 min: "
        f"{load_before} before, {load_after} after): the latencies and CPU shares include "
        f"waiting for the CPU. Program {PROGRAM}, 5 x 5 grid, range 1.5 m. The latency includes "
        "the wait for the receiver's next round (half a period on average). Message bytes: "
        "shared key 5 + 32 tag + 72 header + payload; identity 5 + 64 signature + 2 + "
        "certificate + 72 header + payload.",
        "",
        "## Checking messages: one device, one thread",
        "",
        verify_table(verify),
        "",
        "CPU time of the checking thread (`time.thread_time`, best of 5 passes of 4000 "
        "messages; 200 for a new certificate each message), `cryptography` "
        "(OpenSSL) for Ed25519. Messages from beyond the range of senders not in the "
        "neighbour table are skipped before the check (`far`), so a device with 8 neighbours "
        "at 10 rounds/s checks about 80 messages/s, not the whole swarm's:"
        f" {share(verify['guard_shared_key'])} of one core with the shared key, "
        f"{share(verify['guard_identity_cached_certificate'])} with identities, so "
        "verification is not batched.",
        "",
    ]
    text = "\n".join(lines)
    print(text)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "runtime.md").write_text(text)
    (out / "runtime.json").write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
