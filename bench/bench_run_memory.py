"""Peak memory of `macroswarm run` against the simulated duration (streamed runs, issue 8).

Runs ``python -m macroswarm run constant-movement --replicas 40 --set record_every=1`` for each
duration in a fresh process and reports its peak resident set size (``ru_maxrss`` of the
child): with the samples streamed to Parquet and the picture reading replica 0 only, a hundred
times longer run should need about the same memory.

    nice python bench/bench_run_memory.py [--durations 400 40000] [--replicas 40]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def peak_rss_mb(duration: float, replicas: int, backend: str) -> tuple[float, float]:
    """(peak RSS in MB, wall seconds) of one run in a child process."""
    with tempfile.TemporaryDirectory() as tmp:
        argv = [
            sys.executable, "-c",
            "import resource, sys\n"
            "from macroswarm.cli import main\n"
            "code = main(sys.argv[1:])\n"
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)\n"
            "sys.exit(code)",
            "run", "constant-movement", "--replicas", str(replicas), "--duration", f"{duration:g}",
            "--set", "record_every=1", "--backend", backend, "--out", str(Path(tmp) / "r"),
            "--json",
        ]  # fmt: skip
        t0 = time.perf_counter()
        done = subprocess.run(
            argv, capture_output=True, text=True, env={**os.environ, "MACROSWARM_JAX_CACHE": "off"}
        )
        wall = time.perf_counter() - t0
        if done.returncode != 0:
            raise SystemExit(done.stderr)
        kb = int(done.stderr.strip().splitlines()[-1])
    return kb / 1024, wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--durations", type=float, nargs="+", default=[400.0, 40000.0])
    ap.add_argument("--replicas", type=int, default=40)
    ap.add_argument("--backend", default="numpy")
    args = ap.parse_args()
    print("| duration (s) | replicas | backend | peak RSS (MB) | wall (s) |")
    print("|---|---|---|---|---|")
    for d in args.durations:
        mb, wall = peak_rss_mb(d, args.replicas, args.backend)
        print(f"| {d:g} | {args.replicas} | {args.backend} | {mb:.0f} | {wall:.1f} |", flush=True)
    print(f"(ru_maxrss: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss} kB for this driver)")


if __name__ == "__main__":
    main()
