"""Benchmark of the swarm simulator (``macroswarm.sim.Simulation``): ticks/s and device-rounds/s.

1. A 49-drone V-shape-like program — gradient from the leader + ``C`` of an id-map (``"union"``
   of :class:`~macroswarm.lib.IdMap`: id → position relative to the leader) + ``broadcast`` of
   the leader's slot map + movement toward the slot — on the paper's 7×7 jittered lattice
   (step 150 m, ±12.5 m, range 200 m, leader id 24 flying at 1 m/s), synchronous rounds at
   1 Hz, ``dt`` = 1 s, over 4000 simulated seconds, for B = 1 and B = 80 replicas on both
   backends. numpy at B = 80 runs fewer seconds and is extrapolated (said in the table).
2. A gradient over a moving (Brownian, 1 m/s) swarm of N = 10 000 and 100 000 devices with about
   8 neighbours each (JAX: cell-grid neighbour search; numpy: the exact cell list), for a few
   hundred ticks (JAX) or a few ticks (numpy).

Every run records a sample every 10 s (positions and one output). "wall" includes JAX's
compilation; "steady" is measured by a second run of the same simulation (compiled program
reused). Usage::

    python bench/bench_simulation.py            # everything (long: ~10-20 min on 2 cores)
    python bench/bench_simulation.py --quick    # shorter runs, for a smoke test

Writes ``bench/results/simulation.md`` and ``bench/results/simulation.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from macroswarm.core import ZERO, Field, mid, mux, nbr_vector, norm, random_direction, sense
from macroswarm.lib import C, G_along, IdMap, broadcast, gradient
from macroswarm.sim import Network, Simulation
from macroswarm.sim.world import deployments

RESULTS = Path(__file__).resolve().parent / "results"


def v_shape_like(n_ids: int, spacing: float = 30.0, opening: float = math.pi / 2, gain=0.2):
    """The benchmark's V-shape-like program (leader's heading fixed: +y at 1 m/s)."""
    lead_v = np.array([0.0, 1.0, 0.0])
    heading = lead_v / np.linalg.norm(lead_v)

    def program() -> dict[str, Any]:
        leader = sense("leader")
        pot = gradient(leader)
        to_leader = G_along(pot, ZERO, lambda v: v + nbr_vector())  # leader - me
        known = C(pot, "union", IdMap.single(n_ids, -to_leader))  # id -> me - leader
        xp = known.present.xp
        ids = xp.arange(n_ids)
        followers = known.present.data & (ids != mid().data[..., None])  # meaningful at the leader
        rank = xp.cumsum(followers, axis=-1) - 1
        half = followers.sum(axis=-1, keepdims=True) // 2
        left = rank < half
        i = xp.where(left, rank, rank - half) + 1
        a = xp.where(left, math.pi + opening / 2, math.pi - opening / 2)
        c, s = xp.cos(a), xp.sin(a)
        arm = xp.stack(
            [c * heading[0] - s * heading[1], s * heading[0] + c * heading[1], xp.zeros_like(a)],
            axis=-1,
        )
        slots = Field(xp.where(followers[..., None], (i * spacing)[..., None] * arm, 0.0))
        slot_map = broadcast(leader, slots)  # the leader's id -> slot offset, everywhere
        mine = slot_map.map(
            lambda m: xp.take_along_axis(m, mid().data[:, :, None, None], axis=2)[:, :, 0]
        )
        direction = mine + to_leader  # my slot - me
        follow = lead_v + mux(norm(direction) > 1.0, gain * direction, ZERO)
        return {
            "velocity": mux(leader, lead_v, follow),
            "slot_distance": mux(leader, 0.0, norm(direction)),
        }

    return program


def brownian_gradient() -> dict[str, Any]:
    return {"velocity": random_direction() * 1.0, "gradient": gradient(mid() == 0)}


def _timed(fn: Any) -> tuple[Any, float, float]:
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def bench_v(backend: str, replicas: int, duration: float, steady: float) -> dict[str, Any]:
    n = 49
    sim = Simulation(
        v_shape_like(n),
        deployments.grid((0, 0), (900, 900), step=150, jitter=12.5),
        replicas=replicas,
        radius=200.0,
        max_speed=3.0,
        sensors={"leader": np.arange(n) == n // 2},
        backend=backend,
    )
    kw = dict(record_every=10.0, record=("slot_distance",), chunk=25)
    first, wall, cpu = _timed(lambda: sim.run(duration, **kw))
    second, wall2, cpu2 = _timed(lambda: sim.run(steady, **kw))
    ticks, ticks2 = duration, steady
    per_tick = wall2 / ticks2
    return {
        "case": "V-shape-like (gradient + C id-map + broadcast + move)",
        "backend": backend,
        "B": replicas,
        "N": n,
        "sim_s": duration,
        "wall_s": wall,
        "cpu_s": cpu,
        "steady_ticks_per_s": ticks2 / wall2,
        "device_rounds_per_s": ticks2 * replicas * n / wall2,
        "wall_4000s_s": wall if duration >= 4000 else 4000 * per_tick,
        "extrapolated": duration < 4000,
        "compile_s": max(0.0, wall - ticks * per_tick) if backend == "jax" else 0.0,
        "capacity": second.outcome["neighbours"]["capacity"],
        "reallocations": len(first.stats["reallocations"]),
        "slot_error_end_m": float(np.nanmean(first.outputs["slot_distance"][-1])),
    }


def bench_library_v(backend: str, replicas: int, duration: float, steady: float) -> dict[str, Any]:
    """The library's V-shape (``macroswarm.swarm.v_shape``, the registered ``v-shape`` scenario
    on its defaults: 5.5 m/s, proportional approach), as ``macroswarm run v-shape`` runs it but
    without writing files."""
    from macroswarm.scenarios import registry

    sc = registry.get("v-shape")
    p = {**sc.resolve({}), "replicas": replicas, "seed": 0, "backend": backend}
    sim, kw = sc.build(p)
    kw["chunk"] = 25  # samples per compiled chunk: the same in both runs (one compilation)
    first, wall, cpu = _timed(lambda: sim.run(duration, **kw))
    _, wall2, _ = _timed(lambda: sim.run(steady, **kw))
    per_tick = wall2 / steady
    in_slot = first.metrics["in_slot"]
    return {
        "case": "library v_shape (scenario v-shape: 5.5 m/s, formed V)",
        "backend": backend,
        "B": replicas,
        "N": sim.n,
        "sim_s": duration,
        "wall_s": wall,
        "cpu_s": cpu,
        "steady_ticks_per_s": 1.0 / per_tick,
        "device_rounds_per_s": replicas * sim.n / per_tick,
        "wall_4000s_s": wall if duration >= 4000 else 4000 * per_tick,
        "extrapolated": duration < 4000,
        "compile_s": max(0.0, wall - duration * per_tick) if backend == "jax" else 0.0,
        "capacity": first.outcome["neighbours"]["capacity"],
        "reallocations": len(first.stats["reallocations"]),
        "in_slot_end": float(np.mean(np.asarray(in_slot)[-1])),
    }


def bench_v_network(backend: str, replicas: int, rounds: int, capacity: int) -> dict[str, Any]:
    """The same program on a fixed network (the language engine alone, no simulator)."""
    n = 49
    pos = deployments.grid((0, 0), (900, 900), step=150, jitter=12.5).positions(
        np.arange(replicas, dtype=np.uint64)
    )
    net = Network(pos, 200.0, capacity=capacity)
    prog = v_shape_like(n)
    sensors = {"leader": np.arange(n) == n // 2}
    net.run(prog, rounds, sensors=sensors, backend=backend)
    _, wall, cpu = _timed(lambda: net.run(prog, rounds, sensors=sensors, backend=backend))
    return {
        "case": f"same program, fixed network (Network.run, K={capacity})",
        "backend": backend,
        "B": replicas,
        "N": n,
        "sim_s": rounds,
        "wall_s": wall,
        "cpu_s": cpu,
        "steady_ticks_per_s": rounds / wall,
        "device_rounds_per_s": rounds * replicas * n / wall,
        "wall_4000s_s": 4000 * wall / rounds,
        "extrapolated": True,
        "compile_s": 0.0,
        "capacity": capacity,
        "reallocations": 0,
    }


def bench_gradient(backend: str, n: int, ticks: int, steady: int) -> dict[str, Any]:
    r = 10.0
    side = math.sqrt(n * math.pi * r * r / 8.0)  # about 8 neighbours each
    sim = Simulation(
        brownian_gradient,
        deployments.uniform_box(n, (0.0, 0.0), (side, side)),
        radius=r,
        max_speed=1.0,
        backend=backend,
    )
    every = 10.0 if ticks % 10 == 0 and steady % 10 == 0 else 1.0
    kw = dict(record_every=every, record=("gradient",), chunk=max(1, int(steady / every)))
    first, wall, cpu = _timed(lambda: sim.run(float(ticks), **kw))
    second, wall2, _ = _timed(lambda: sim.run(float(steady), **kw))
    per_tick = wall2 / steady
    return {
        "case": "gradient over a moving swarm (Brownian 1 m/s, ~8 neighbours)",
        "backend": backend,
        "B": 1,
        "N": n,
        "sim_s": ticks,
        "wall_s": wall,
        "cpu_s": cpu,
        "steady_ticks_per_s": 1.0 / per_tick,
        "device_rounds_per_s": n / per_tick,
        "wall_4000s_s": 4000 * per_tick,
        "extrapolated": True,
        "compile_s": max(0.0, wall - ticks * per_tick) if backend == "jax" else 0.0,
        "capacity": second.outcome["neighbours"]["capacity"],
        "reallocations": len(first.stats["reallocations"]),
    }


def table(rows: list[dict[str, Any]]) -> str:
    head = (
        "| case | backend | B | N | simulated s | wall s (incl. compile) | compile + re-alloc s | "
        "steady ticks/s | device-rounds/s | 4000 s run, s | K | re-allocs |\n"
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
    )
    lines = []
    for r in rows:
        est = f"{r['wall_4000s_s']:.1f}" + (" (extrapolated)" if r["extrapolated"] else "")
        lines.append(
            f"| {r['case']} | {r['backend']} | {r['B']} | {r['N']:,} | {r['sim_s']:g} | "
            f"{r['wall_s']:.1f} | {r['compile_s']:.1f} | {r['steady_ticks_per_s']:.1f} | "
            f"{r['device_rounds_per_s']:,.0f} | {est} | {r['capacity']} | {r['reallocations']} |"
        )
    return head + "\n".join(lines) + "\n"


def _markdown(rows: list[dict[str, Any]]) -> str:
    machine = f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"
    load = os.getloadavg()
    return (
        "# Simulator benchmark (`bench/bench_simulation.py`)\n\n"
        f"Machine: {machine}; load average at the end {load[0]:.1f} (wall times include "
        "whatever else ran; `cpu_s` in the JSON is this process's CPU time).\n\n"
        + table(rows)
        + '\n"4000 s run": the measured wall time of a full 4000 s run, or the steady per-tick '
        'time × 4000 where marked extrapolated. "compile + re-alloc": wall time beyond the '
        "steady rate (JAX compilation, and the chunks redone after a neighbour-capacity "
        "overflow, with their recompilation). K: neighbour slots per device (self included) "
        "at the end. The V-shape-like program is a load test (it does not hold a tidy V); the "
        "library v_shape forms its V (`in_slot_end` in the JSON: the fraction of followers "
        "within 2 m of their slot at the end).\n"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    ap.add_argument("--only", choices=("v", "gradient"), help="run one part only")
    ap.add_argument("--render", action="store_true", help="rewrite the .md from the .json")
    args = ap.parse_args()
    if args.render:
        rows = json.loads((RESULTS / "simulation.json").read_text())
        (RESULTS / "simulation.md").write_text(_markdown(rows))
        return
    q = args.quick
    rows: list[dict[str, Any]] = []

    def add(row: dict[str, Any]) -> None:
        rows.append(row)
        print(table([row]).splitlines()[-1], flush=True)

    print(table([]), end="", flush=True)
    if args.only in (None, "v"):
        full = 500.0 if q else 4000.0
        add(bench_v("jax", 1, full, 500.0 if not q else 250.0))
        add(bench_v("numpy", 1, 500.0 if q else full, 250.0))
        add(bench_v("jax", 80, 250.0 if q else full, 250.0 if q else 500.0))
        add(bench_v("numpy", 80, 50.0 if q else 250.0, 50.0 if q else 250.0))
        cap = rows[-2]["capacity"]
        add(bench_v_network("jax", 80, 50 if q else 250, cap))
        add(bench_library_v("jax", 80, 250.0 if q else 4000.0, 125.0 if q else 500.0))
        add(bench_library_v("numpy", 80, 50.0 if q else 100.0, 50.0 if q else 100.0))
    if args.only in (None, "gradient"):
        add(bench_gradient("jax", 10_000, 100 if q else 500, 100 if q else 250))
        add(bench_gradient("numpy", 10_000, 10 if q else 20, 10 if q else 20))
        add(bench_gradient("jax", 100_000, 20 if q else 100, 20 if q else 50))
        add(bench_gradient("numpy", 100_000, 3 if q else 5, 3 if q else 5))

    md = _markdown(rows)
    RESULTS.mkdir(parents=True, exist_ok=True)
    suffix = "-quick" if q else ""
    (RESULTS / f"simulation{suffix}.md").write_text(md)
    (RESULTS / f"simulation{suffix}.json").write_text(json.dumps(rows, indent=2) + "\n")
    print(f"\nwrote {RESULTS / f'simulation{suffix}.md'}")


if __name__ == "__main__":
    main()
