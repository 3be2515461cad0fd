"""Per-construct overhead on numpy at small N (issue 36, item 5): the paper's 49-drone V.

The ``v-shape`` scenario (its defaults: 7×7 lattice, leader in the centre) on the numpy
backend at B = 1 and B = 16: µs per device-round of the whole simulated tick (program, neighbour
search, inbox, kinematics, metrics and recording as the scenario runs them), wall and process
CPU time, the best of ``--repeats`` runs after a warm-up run. Also the program alone: the
aggregate round (``Simulation``'s tick minus the rest) is not separable without the simulator's
internals, so ``--profile`` prints a cProfile of one run instead (sorted by internal time).

On a shared machine the CPU time is the steadier number (wall time includes waiting for a core).

Usage::

    nice python bench/bench_numpy_overhead.py [--replicas 1 16] [--duration 60] [--repeats 5]
    nice python bench/bench_numpy_overhead.py --profile [--duration 200]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time
from typing import Any


def build(b: int) -> tuple[Any, dict[str, Any]]:
    """The ``v-shape`` simulation at ``b`` replicas on numpy, and its run options."""
    from macroswarm.scenarios import get

    sc = get("v-shape")
    p = sc.resolve({})
    p.update(seed=0, replicas=b, backend="numpy")
    return sc.build(p)


def measure(b: int, duration: float, repeats: int) -> dict[str, float]:
    """Best wall and CPU µs per device-round over ``repeats`` runs of ``duration`` seconds."""
    sim, run = build(b)
    sim.run(min(duration, 10.0), **run)  # warm-up
    rounds = duration / sim.dt
    walls, cpus = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        sim.run(duration, **run)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    per = 1e6 / (sim.n * b * rounds)
    return {
        "b": b,
        "n": sim.n,
        "rounds": rounds,
        "wall_us": min(walls) * per,
        "cpu_us": min(cpus) * per,
        "cpu_ms_per_round": 1e3 * min(cpus) / rounds,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--replicas", nargs="+", type=int, default=[1, 16])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--profile", action="store_true", help="cProfile one run (B = first)")
    ap.add_argument("--top", type=int, default=40)
    ap.add_argument("--label", default="")
    a = ap.parse_args()
    if a.profile:
        sim, run = build(a.replicas[0])
        sim.run(10.0, **run)
        pr = cProfile.Profile()
        pr.enable()
        sim.run(a.duration, **run)
        pr.disable()
        st = pstats.Stats(pr)
        st.sort_stats("tottime").print_stats(a.top)
        st.sort_stats("cumulative").print_stats(a.top)
        return
    for b in a.replicas:
        r = measure(b, a.duration, a.repeats)
        print(
            f"{a.label:8s} v-shape numpy B={r['b']:<3d} N={r['n']} "
            f"wall {r['wall_us']:7.2f} µs/device-round, CPU {r['cpu_us']:7.2f} µs/device-round "
            f"({r['cpu_ms_per_round']:.2f} ms CPU a round)",
            flush=True,
        )


if __name__ == "__main__":
    main()
