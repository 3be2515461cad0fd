"""Where a compiled JAX tick goes, by stage and by kernel (issue 36).

Runs a simulation on JAX, traces a steady run with ``jax.profiler`` (a Perfetto trace) and
sums the time of every XLA kernel, attributed to the tick's stages through the names the
simulator gives them (:func:`macroswarm.engine.jit.stage`: ``round``, ``perception``,
``network``, ``links/search``, ``links/carry``, ``links/reading``; ``(other)`` is outside every
stage: the chunk's start and end, the samples' metrics). The persistent compilation cache is
switched off for this process (a cached executable keeps no stage names).

Usage::

    python bench/profile_tick.py vicsek 100000            # bench_moving's Vicsek swarm
    python bench/profile_tick.py rescue 55 --replicas 64   # a scenario by name (its own N)
    python bench/profile_tick.py v-shape-large 1000 --search cells --top 30

Prints the steady ms per tick, the kernels' ms per tick by stage, and the largest kernels.
"""

from __future__ import annotations

import argparse
import collections
import glob
import gzip
import json
import os
import re
import sys
import tempfile
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_moving import build, timed_runs  # noqa: E402

STAGES = ("perception", "round", "network", "links", "search", "carry", "reading")


def stage_of(op_name: str) -> str:
    """The stage path (``links/search``) in an HLO ``op_name``, or ``(other)``."""
    parts = [p for p in op_name.split("/") if p in STAGES]
    return "/".join(parts) or "(other)"


def kernel_stages(hlo: str) -> dict[str, tuple[str, str]]:
    """Kernel (instruction) name → ``(stage, op_name)`` from a compiled module's text."""
    out: dict[str, tuple[str, str]] = {}
    for line in hlo.splitlines():
        m = re.match(r"\s*(?:ROOT )?%?([\w.\-]+) = .*?metadata=\{(.*?)\}", line)
        if m:
            op = re.search(r'op_name="([^"]*)"', m.group(2))
            name = op.group(1) if op else ""
            out.setdefault(m.group(1), (stage_of(name), name))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", help="vicsek, formation, rescue or a scenario name")
    ap.add_argument("n", type=int)
    ap.add_argument("--replicas", type=int, default=1)
    ap.add_argument("--ticks", type=int, default=10)
    ap.add_argument("--search", default=None)
    ap.add_argument("--top", type=int, default=20)
    a = ap.parse_args()
    os.environ["MACROSWARM_JAX_CACHE"] = "off"
    import jax

    from macroswarm.core.backend import get
    from macroswarm.engine import jit as jitmod

    get("jax")
    seen: dict[str, Any] = {}
    plain_get = jitmod.JitCache.get

    def get_and_keep(self: Any, key: Any, make: Any, on_miss: Any = None) -> Any:
        fn = plain_get(self, key, make, on_miss)

        def call(*args: Any) -> Any:
            seen["fn"], seen["args"] = fn, args
            return fn(*args)

        return call

    jitmod.JitCache.get = get_and_keep  # the chunk the runs call, and its arguments
    sim = build(a.what, a.n, a.replicas, search=a.search)
    dur = a.ticks * sim.dt
    _, ts, _ = timed_runs(sim, a.ticks, runs=3)
    plan = sim._first_plan()
    steady = 1e3 * min(ts) / a.ticks
    print(f"{a.what} N={sim.n} B={a.replicas} {plan.method} K={plan.capacity}: "
          f"steady {steady:.2f} ms per tick ({1e6 * min(ts) / (a.ticks * sim.n * a.replicas):.3f}"
          " us per device-tick)")  # fmt: skip
    names = kernel_stages(seen["fn"].lower(*seen["args"]).compile().as_text())
    with tempfile.TemporaryDirectory() as d:
        with jax.profiler.trace(d, create_perfetto_trace=True):
            sim.run(dur, record_every=dur, chunk=1)
        trace = sorted(glob.glob(d + "/**/*.trace.json.gz", recursive=True))[-1]
        with gzip.open(trace) as f:
            events = json.load(f)["traceEvents"]
    total: collections.Counter = collections.Counter()
    count: collections.Counter = collections.Counter()
    for e in events:
        if e.get("ph") == "X" and e["name"] in names:
            total[e["name"]] += e["dur"]
            count[e["name"]] += 1
    by_stage: collections.Counter = collections.Counter()
    for k, us in total.items():
        if not k.startswith(("cond", "while")):  # (wrappers: their kernels count on their own)
            by_stage[names[k][0]] += us
    print(f"kernels, ms per tick (sum {sum(by_stage.values()) / 1e3 / a.ticks:.2f}):")
    for st, us in by_stage.most_common():
        print(f"  {us / 1e3 / a.ticks:9.2f}  {st}")
    print("largest kernels, ms per tick (calls per tick):")
    for k, us in total.most_common(a.top):
        print(f"  {us / 1e3 / a.ticks:9.2f} ({count[k] / a.ticks:5.1f})  {k[:36]:36s} "
              f"{names[k][0]:14s} {names[k][1][-60:]}")  # fmt: skip


if __name__ == "__main__":
    main()
