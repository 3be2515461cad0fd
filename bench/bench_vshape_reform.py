"""Which V re-forms faster after failures: arms by halves (the reference) or alternating?

The paper's setup at its own scale: an ``n × n`` jittered lattice (150 m step, ±12.5 m, 200 m
range), the centre device the leader (standing still), followers at 5.5 m/s, a V of 30 m slots
with arms 90° apart (``VShape(30, π/2, arms)``), confidence 1 m, ε = 2 m. At ``fail_at`` 30 % of
the devices (never the leader) are removed; the survivors re-rank and re-form.

Per run (one seed, one variant) it reports, from the true positions and the slot each follower
holds (``FormationState.offset``, recorded every second):

- ``formed``: the first time the mean slot error of the followers is under ε (before failures);
- ``reform``: seconds after the failure until the mean slot error of the alive followers is
  back under ε (and ``all``: until every alive follower is within ε);
- ``peak``: the largest mean slot error after the failure, m;
- ``moved``: the mean distance between a survivor's slot before and after (m), i.e. how far
  the re-ranking sends it.

Variants: arms ``halves`` and ``alternating`` with the default id-based allocation, and
``distance_based`` (for which the arms do not matter: it picks from the same slot positions).

Usage (numpy, a few minutes on one core; ``nice`` it)::

    nice python bench/bench_vshape_reform.py                 # 7x7 and 9x9, seeds 0-2
    nice python bench/bench_vshape_reform.py --sizes 7 --seeds 1 --quick

Writes ``bench/results/vshape_reform.md`` and ``.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from macroswarm.core import mid
from macroswarm.files import atomic, write_json
from macroswarm.sim import Failures, Simulation
from macroswarm.sim.world import deployments
from macroswarm.swarm.pattern import VShape, distance_based, formation, id_based

RESULTS = Path(__file__).resolve().parent / "results"
STEP, JITTER, RADIUS, SPEED = 150.0, 12.5, 200.0, 5.5
SPACING, OPENING, CONF = 30.0, math.pi / 2, 1.0
EPS = 2.0 * CONF
FRACTION = 0.3


def run_one(n: int, seed: int, arms: str, allocation: str, fail_at: float, after: float) -> dict:
    """One run; returns the measurements of the module docstring."""
    leader = n * n // 2
    shape = VShape(SPACING, OPENING, arms)
    alloc = id_based if allocation == "id" else distance_based

    def program():
        st = formation(mid() == leader, shape, CONF, max_speed=SPEED, allocation=alloc)
        return {"velocity": st.velocity, "offset": st.offset}

    side = (n - 1) * STEP
    sim = Simulation(
        program,
        deployments.grid((0.0, 0.0), (side, side), step=STEP, jitter=JITTER),
        seed=seed,
        radius=RADIUS,
        dt=1.0,
        max_speed=SPEED,
        failures=Failures(fraction=FRACTION, at=fail_at, protected=[leader]),
    )
    res = sim.run(duration=fail_at + after, record_every=1.0, record=("offset",))
    p, off, alive, t = res.positions[:, 0], res.outputs["offset"][:, 0], res.alive[:, 0], res.times
    followers = alive & (np.arange(n * n) != leader)  # (T, N)
    err = np.linalg.norm(p - p[:, leader : leader + 1] - off, axis=-1)
    mean = np.where(followers, err, 0.0).sum(-1) / np.maximum(followers.sum(-1), 1)
    worst = np.where(followers, err, 0.0).max(-1)

    def first(mask: np.ndarray) -> float:
        idx = np.flatnonzero(mask)
        return float(t[idx[0]]) if idx.size else math.inf

    before = t < fail_at
    after_mask = t >= fail_at + 1.0
    survivors = alive[-1] & (np.arange(n * n) != leader)
    i0 = np.flatnonzero(before)[-1]
    moved = np.linalg.norm(off[-1] - off[i0], axis=-1)[survivors].mean()
    # reform: the first time after the failure from which the error has dropped under eps
    # (after first rising above it: the slots of removed followers are released only after
    # `hold` plus the message retention)
    rose = after_mask & (mean > EPS)
    t_rose = first(rose)
    settle = after_mask & (t > t_rose) & (mean <= EPS)
    settle_all = after_mask & (t > t_rose) & (worst <= EPS)
    return {
        "n": n,
        "seed": seed,
        "arms": arms,
        "allocation": allocation,
        "formed": first(before & (mean <= EPS)),
        "reform": first(settle) - fail_at,
        "all": first(settle_all) - fail_at,
        "peak": float(mean[after_mask].max()),
        "moved": float(moved),
        "final_error": float(mean[-1]),
    }


VARIANTS = [("halves", "id"), ("alternating", "id"), ("halves", "distance")]
"""(arms, allocation) pairs. With ``distance_based`` the arms do not matter (the nearest-first
greedy picks from the same set of slot positions, whichever rank labels them; measured:
identical runs), so it has one row."""


def table(rows: list[dict]) -> str:
    """The Markdown table of the runs (median [min, max] over the seeds)."""
    sizes = sorted({r["n"] for r in rows})
    seeds = sorted({r["seed"] for r in rows})
    lines = [
        "# V re-formation after 30 % failures (bench/bench_vshape_reform.py)",
        "",
        f"150 m lattice, 200 m range, 5.5 m/s, V 30 m / 90°, eps {EPS} m; numpy; seeds "
        f"{seeds[0]}..{seeds[-1]}; failures at 500 s (7×7) / 700 s (9×9); times in s after the "
        "failure, median [min, max]; peak and moved: medians.",
        "",
        "| lattice | arms | allocation | formed at, s | re-formed (mean error < eps) "
        "| all within eps | peak mean error, m | a survivor's slot moved, m |",
        "|---|---|---|---|---|---|---|---|",
    ]

    def stat(vals: list[float]) -> str:
        v = np.asarray(vals, dtype=float)
        return f"{np.median(v):.0f} [{v.min():.0f}, {v.max():.0f}]"

    for n in sizes:
        for arms, alloc in VARIANTS:
            rs = [r for r in rows if r["n"] == n and r["arms"] == arms and r["allocation"] == alloc]
            if not rs:
                continue
            lines.append(
                f"| {n}×{n} | {arms} | {alloc} | {stat([r['formed'] for r in rs])} "
                f"| {stat([r['reform'] for r in rs])} | {stat([r['all'] for r in rs])} "
                f"| {np.median([r['peak'] for r in rs]):.0f} "
                f"| {np.median([r['moved'] for r in rs]):.0f} |"
            )
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[7, 9])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="shorter runs (a smoke test)")
    args = ap.parse_args()
    if hasattr(os, "nice"):
        os.nice(10)
    rows = []
    for n in args.sizes:
        fail_at = 500.0 if n <= 7 else 700.0
        after = 300.0 if args.quick else 900.0
        for arms, alloc in VARIANTS:
            for seed in range(args.seeds):
                t0 = time.perf_counter()
                r = run_one(n, seed, arms, alloc, fail_at, after)
                r["wall_s"] = time.perf_counter() - t0
                rows.append(r)
                print(json.dumps(r), flush=True)
    text = table(rows)
    print(text)
    RESULTS.mkdir(exist_ok=True)
    with atomic(RESULTS / "vshape_reform.md") as tmp:
        tmp.write_text(text, encoding="utf-8")
    write_json(RESULTS / "vshape_reform.json", rows)


if __name__ == "__main__":
    main()
