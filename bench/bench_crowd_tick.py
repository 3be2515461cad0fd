"""A tick of the 10 000-drone V in a crowd (issue 13): the whole program, JAX, steady.

The ``v-shape-large`` scenario at ``n`` drones, deployed where the kinematic model of
``bench_formation_crowding.py`` has the followers at ``--at`` simulated seconds (their streams
toward the arms: up to 100 devices within 200 m where the lattice has 8), runs ``--seconds``
simulated seconds twice: the second run reuses the compiled scan. Prints the neighbour-search
plan, ms per tick and simulated seconds per wall second; with ``--search-only`` also the
search alone on the first tick's input (ms, median of 20).

Usage: ``python bench/bench_crowd_tick.py [--n 10000] [--at 0 8000 16000] [--seconds 40]``.
Run the same script against two checkouts to compare them (prints, touches no file).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_formation_crowding as crowd  # noqa: E402  (puts the checkout on sys.path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--at", type=int, nargs="+", default=[0, 8000, 16000])
    ap.add_argument("--seconds", type=float, default=40.0)
    ap.add_argument("--search-only", action="store_true")
    args = ap.parse_args()
    if args.n < 2 or args.seconds <= 0 or min(args.at) < 0:
        ap.error("--n must be at least 2, --seconds positive and every --at >= 0")
    from macroswarm.scenarios import _formation_large as large
    from macroswarm.scenarios import get

    snaps = crowd.positions_at(args.n, sorted(set(args.at)))
    sc = get("v-shape-large")
    for t in args.at:
        leader = large.lattice(args.n, 150.0, 12.5, 0)[1]
        snap = snaps[t]
        real = large.lattice
        large.lattice = lambda *a, snap=snap, leader=leader: (snap, leader)  # this deployment
        try:
            p = sc.resolve({"n": args.n})
            p.update(backend="jax", replicas=1, seed=0)
            sim, run = sc.build(p)
        finally:
            large.lattice = real
        run = {**run, "record_every": args.seconds}
        t0 = time.perf_counter()
        sim.run(args.seconds, **run)
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        res = sim.run(args.seconds, **run)
        wall = time.perf_counter() - t0
        ended = res.outcome["neighbours"]  # the plan the run ended with (sized for this crowd)
        plan = {k: ended[k] for k in ("capacity", "candidates", "cell_capacity") if k in ended}
        print(
            f"| {t} | {plan} | {1e3 * wall / args.seconds:.1f} ms | "
            f"{args.seconds / wall:.1f} sim s / wall s | first run {first:.1f} s |",
            flush=True,
        )
        if args.search_only:
            search_alone(sim, snap)


def search_alone(sim, snap: np.ndarray) -> None:
    import jax
    import jax.numpy as jnp

    from macroswarm.sim.world.search import initial_plan, search
    from macroswarm.sim.world.search.ranges import settled_ranges

    pos = snap[None]
    r = np.asarray(sim.radius, float).reshape(1)
    rho2 = settled_ranges(pos, r, 20)
    plan, _ = initial_plan(pos, r, None, "cells", 20)
    args = (jnp.asarray(pos), jnp.asarray(r), jnp.asarray(np.ones(pos.shape[:2], bool)))
    fn = jax.jit(lambda a, b, c, d: search(a, b, c, plan, d))
    jax.block_until_ready(fn(*args, jnp.asarray(rho2)))
    ts = []
    for _ in range(20):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args, jnp.asarray(rho2)))
        ts.append(time.perf_counter() - t0)
    print(f"|   search alone | {plan.config()} | {1e3 * np.median(ts):.1f} ms |", flush=True)


if __name__ == "__main__":
    main()
