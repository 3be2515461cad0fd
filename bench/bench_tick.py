"""The simulator's per-tick cost on JAX (issue 13): the tick's stages alone and whole runs.

* **stages**: each of the tick's network stages jitted alone on realistic inputs — a
  49-drone swarm as dense as the formed V (a 7 × 7 lattice at 66 m, ±12.5 m jitter, 200 m
  range: degree up to 31; the next topology: every device moved by N(0, 8 m)), B = 80
  replicas, K = 33 slots: the dense neighbour search, ``carry_edges`` (topology changed: the
  matching branch), ``deliver``, ``reading``; ms per tick (median of repeats);
* **empty**: the simulator alone, a program that only moves the devices (a random walk at
  1 m/s, so that the topology changes) from the lattice at 70 m, B = 80, N = 49, capacity 33:
  µs per device-round, steady (a second run of the compiled scan); and the same swarm flying
  rigidly at 1 m/s (a topology that never changes, as a formed V).

The 49-drone V with the id allocation is ``bench/bench_formations.py --case "V 49 B=80 id"``.
Usage: ``nice python bench/bench_tick.py [--stages] [--empty]`` (both by default); prints rows.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

B, N, K, R = 80, 49, 33, 200.0


def positions(seed: int = 0, shift: float = 0.0, step: float = 66.0) -> np.ndarray:
    """``(B, N, 3)`` jittered 7 × 7 lattice positions (plus a per-device shift)."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(np.arange(7), np.arange(7)), -1).reshape(-1, 2) * step
    p = np.zeros((B, N, 3))
    p[..., :2] = g[None] + rng.uniform(-12.5, 12.5, (B, N, 2))
    if shift:
        p[..., :2] += rng.normal(0.0, shift, (B, N, 2))
    return p


def timeit(fn, *args, reps: int = 30) -> float:
    """Median wall ms of ``fn(*args)`` (compiled first)."""
    import jax

    jax.block_until_ready(fn(*args))
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        jax.block_until_ready(fn(*args))
        ts.append(time.perf_counter() - t)
    return 1e3 * float(np.median(ts))


def _maybe(fn, *args) -> float:
    """``fn(*args)``, or NaN where the code measured lacks the feature (an older checkout)."""
    try:
        return fn(*args)
    except (AttributeError, TypeError):
        return float("nan")


def stages() -> dict[str, float]:
    """ms per tick of each stage alone."""
    import jax

    from macroswarm.core.backend import get
    from macroswarm.engine import inbox

    jnp = get("jax")
    from macroswarm.sim.world.search import SearchPlan, search

    plan = SearchPlan(K)
    p0, p1 = jnp.asarray(positions()), jnp.asarray(positions(0, 8.0))
    radius = jnp.full((B,), R)
    alive = jnp.ones((B, N), bool)
    srch = jax.jit(lambda p: search(p, radius, alive, plan)[:2])
    idx0, v0 = srch(p0)
    idx1, v1 = srch(p1)
    deg = int(np.asarray(v0).sum(axis=2).max()) - 1
    changed = float(np.mean(np.any(np.asarray(idx0) != np.asarray(idx1), axis=2)))
    rng = np.random.default_rng(1)
    edge = jnp.asarray(np.where(np.asarray(v0)[:, :, 1:], rng.integers(0, 50, (B, N, K - 1)), 0))
    carry = jax.jit(lambda a, b, c, d, e: inbox.carry_edges(jnp, a, b, c, d, e))
    fire = jnp.ones((B, N), bool)
    seeds = jnp.arange(B, dtype=jnp.uint64)
    ids = jnp.broadcast_to(jnp.arange(N, dtype=jnp.int64), (B, N))
    tick = jnp.int64(60)
    deliv = jax.jit(lambda e, i, v, f: inbox.deliver(jnp, e, i, v, f, tick, seeds, ids, None))
    deliv0 = jax.jit(lambda e, i, v: inbox.deliver(jnp, e, i, v, None, tick, seeds, ids, None))
    max_age = jnp.full((B,), 3, jnp.int64)
    read = jax.jit(lambda e, i, v: inbox.reading(jnp, e, i, v, tick, 1, max_age))
    return {
        "max degree": deg,
        "rows changed": changed,
        "search ms": timeit(srch, p1),
        "carry_edges ms (changed)": timeit(carry, idx0, v0, edge, idx1, v1),
        "carry_edges ms (same)": timeit(carry, idx1, v1, edge, idx1, v1),
        "deliver ms": timeit(deliv, edge, idx1, v1, fire),
        "deliver ms (all fired)": _maybe(timeit, deliv0, edge, idx1, v1),
        "reading ms": timeit(read, edge, idx1, v1),
    }


def empty(duration: float = 300.0, rigid: bool = False) -> dict[str, float]:
    """µs per device-round of the simulator alone (steady): a random walk, or (``rigid``) the
    whole swarm flying at 1 m/s along x (a topology that never changes, as a formed V)."""
    from macroswarm.core import random_direction, vec
    from macroswarm.sim import Simulation

    def program():
        return {"velocity": vec(1.0, 0.0, 0.0) if rigid else random_direction() * 1.0}

    sim = Simulation(
        program,
        positions(step=70.0),
        replicas=B,
        radius=R,
        max_speed=3.0,
        backend="jax",
        capacity=K,
    )
    kw = dict(record_every=10.0, chunk=int(duration / 10))
    sim.run(duration, **kw)
    w, c = time.perf_counter(), time.process_time()
    res = sim.run(duration, **kw)
    w, c = time.perf_counter() - w, time.process_time() - c
    dr = duration * B * N
    return {
        "capacity": res.outcome["neighbours"]["capacity"],
        "wall µs / device-round": 1e6 * w / dr,
        "cpu µs / device-round": 1e6 * c / dr,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stages", action="store_true")
    ap.add_argument("--empty", action="store_true")
    a = ap.parse_args()
    both = not (a.stages or a.empty)
    if a.stages or both:
        for k, v in stages().items():
            print(f"{k:28s} {v:.3f}")
    if a.empty or both:
        for rigid in (False, True):
            for k, v in empty(rigid=rigid).items():
                print(f"{'rigid ' if rigid else 'walk '}{k:28s} {v:.3f}")


if __name__ == "__main__":
    main()
