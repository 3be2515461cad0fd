"""The JAX neighbour search of a moving swarm alone (issue 36, item 1), ms per call.

A jittered square lattice (step 10 m, ±2 m, range 20 m: about 12 devices in range, as
:mod:`bench_moving`'s Vicsek swarm), B = 1, N = side²; the positions searched are the lattice
moved by up to 1 m per device. Rows: the ``"cells"`` search; the ``"verlet"`` list's build
(the cell search at ``radius + skin``) and a tick's slots from a kept list (the lists last
``skin · 0.49 / step`` ticks: at 1 m per tick about 3); best of 3 after a compiling call.

Usage: ``nice python bench/bench_search.py --sides 32 100 316 1000`` (prints one JSON line per
size). Run it under ``PYTHONPATH=<another checkout>`` to measure that one's code.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

R = 20.0


def lattice(side: int, seed: int = 0, shift: float = 0.0) -> np.ndarray:
    """``(1, side², 3)`` the jittered lattice, every device then moved up to ``shift`` m."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2) * 10.0
    p = np.zeros((1, side * side, 3))
    p[..., :2] = g[None] + rng.uniform(-2.0, 2.0, (1, side * side, 2))
    a = rng.uniform(0, 2 * np.pi, side * side)
    p[0, :, 0] += shift * np.cos(a)
    p[0, :, 1] += shift * np.sin(a)
    return p


def best_ms(fn: Any, *args: Any, reps: int = 3) -> float:
    import jax

    jax.block_until_ready(fn(*args))
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        jax.block_until_ready(fn(*args))
        ts.append(time.perf_counter() - t)
    return 1e3 * min(ts)


def measure(side: int) -> dict[str, Any]:
    import jax

    from macroswarm.core.backend import get
    from macroswarm.sim.world.search import initial_plan, search, verlet

    jnp = get("jax")
    p0, p1 = lattice(side), jnp.asarray(lattice(side, shift=1.0))
    radius, alive = jnp.full((1,), R), jnp.ones((1, side * side), bool)
    cp, _ = initial_plan(p0, np.full(1, R), None, "cells")
    vp, _ = initial_plan(p0, np.full(1, R), None, "verlet", step=1.0)
    cand, count, _, _ = verlet.build(jnp.asarray(p0), radius, alive, vp)
    return {
        "n": side * side,
        "K": cp.capacity,
        "listed": vp.listed,
        "skin_m": vp.skin,
        "cells_ms": best_ms(jax.jit(lambda p: search(p, radius, alive, cp)[:2]), p1),
        "verlet_build_ms": best_ms(jax.jit(lambda p: verlet.build(p, radius, alive, vp)[:2]), p1),
        "verlet_tick_ms": best_ms(
            jax.jit(lambda c, k, p: verlet.slots(c, k, p, radius, alive, vp.capacity)[:2]),
            cand,
            count,
            p1,
        ),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sides", nargs="+", type=int, default=[32, 100, 316, 1000])
    ap.add_argument("--label", default="")
    a = ap.parse_args()
    for side in a.sides:
        print(json.dumps({"label": a.label, **measure(side)}), flush=True)


if __name__ == "__main__":
    main()
