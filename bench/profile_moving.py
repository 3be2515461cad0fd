"""Where a moving swarm's tick goes on JAX (issue 36, item 1): stages alone and ablations.

The Vicsek swarm of :mod:`bench_moving` (jittered lattice, step 10 m, range 20 m, about 12
devices in range, 1 m/s) at N devices, B = 1:

* **stages alone**, each jitted by itself, ms per call (best of a few): the neighbour search
  at the initial positions (``search``); ``carry_edges`` from those slots to the slots after
  every device moved 1 m in a random direction (``carry``); ``deliver``; ``reading``;
* **whole ticks** (steady scan, ms per tick): the Vicsek program; a random walk at 1 m/s (the
  same topology changes, no neighbour reads: the simulator alone); a rigid translation (no
  topology change).

Usage: ``nice python bench/profile_moving.py --sizes 10000 100000 1000000`` (prints rows and
writes ``--out`` JSON).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_moving import RADIUS, build, timed_runs  # noqa: E402


def best_ms(fn: Any, *args: Any, reps: int = 3) -> float:
    """Best wall ms of ``fn(*args)`` over ``reps`` calls after a compiling one."""
    import jax

    jax.block_until_ready(fn(*args))
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        jax.block_until_ready(fn(*args))
        ts.append(time.perf_counter() - t)
    return 1e3 * min(ts)


def stages(n: int) -> dict[str, float]:
    """ms of each network stage alone at ``n`` devices."""
    import jax

    from macroswarm.core.backend import get
    from macroswarm.engine import inbox
    from macroswarm.sim.world.search import initial_plan, search

    jnp = get("jax")
    sim = build("vicsek", n, 1)
    p0 = np.asarray(sim.initial_positions, float)
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 2 * np.pi, p0.shape[:2])
    p1 = p0 + np.stack([np.cos(a), np.sin(a), 0 * a], -1)
    radius = np.full(1, RADIUS)
    plan, need = initial_plan(p0, radius, None, None)
    alive = jnp.ones(p0.shape[:2], bool)
    srch = jax.jit(lambda p: search(p, jnp.asarray(radius), alive, plan)[:2])
    idx0, v0 = srch(jnp.asarray(p0))
    idx1, v1 = srch(jnp.asarray(p1))
    k = idx0.shape[2]
    edge = jnp.where(v0[:, :, 1:], 5, inbox.NEVER)
    carry = jax.jit(lambda a, b, c, d, e: inbox.carry_edges(jnp, a, b, c, d, e))
    seeds = jnp.arange(1, dtype=jnp.uint64)
    ids = jnp.broadcast_to(jnp.arange(p0.shape[1], dtype=jnp.int64), p0.shape[:2])
    tick = jnp.int64(7)
    deliv = jax.jit(lambda e, i, v: inbox.deliver(jnp, e, i, v, None, tick, seeds, ids, None))
    max_age = jnp.full((1,), 5, jnp.int64)
    read = jax.jit(lambda e, i, v: inbox.reading(jnp, e, i, v, tick, 1, max_age))
    return {
        "n": p0.shape[1],
        "K": k,
        "max degree": need - 1,
        "candidates": list(plan.candidates),
        "search": best_ms(srch, jnp.asarray(p1)),
        "carry": best_ms(carry, idx0, v0, edge, idx1, v1),
        "deliver": best_ms(deliv, edge, idx1, v1),
        "reading": best_ms(read, edge, idx1, v1),
    }


def whole(n: int, kind: str, ticks: int) -> float:
    """Steady ms per tick of a whole run of ``kind`` (``vicsek``, ``walk``, ``rigid``)."""
    from macroswarm.core import random_direction, vec
    from macroswarm.sim import Simulation

    sim = build("vicsek", n, 1)
    if kind != "vicsek":

        def program() -> Any:
            return {"velocity": vec(1.0, 0.0, 0.0) if kind == "rigid" else random_direction()}

        sim = Simulation(program, sim.deployment, radius=RADIUS, max_speed=1.0, backend="jax")
    _, ts, _ = timed_runs(sim, ticks)
    return 1e3 * min(ts) / ticks


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", type=int, default=[10_000, 100_000, 1_000_000])
    ap.add_argument("--whole", nargs="*", default=["vicsek", "walk", "rigid"])
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    from macroswarm.core.backend import get

    get("jax")
    rows = []
    for n in a.sizes:
        r: dict[str, Any] = stages(n)
        ticks = 10 if n >= 1_000_000 else 20
        for kind in a.whole:
            r[f"tick {kind}"] = whole(n, kind, ticks)
        print(json.dumps(r), flush=True)
        rows.append(r)
    if a.out:
        Path(a.out).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
