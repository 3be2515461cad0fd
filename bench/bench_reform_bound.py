"""How close a large V re-forms after 30 % failures to the travel-time bound.

``v-shape-large`` (paper geometry: 150 m lattice, ±12.5 m jitter, 200 m range, 5.5 m/s, V of
30 m slots and 90° between the arms, ε = 2 m, the ``tree`` allocation keeping the survivors'
order; the devices are not told the swarm's size) with ``n`` drones forms; at ``fail_at``
30 % of the drones (never the leader) are removed. From the true positions and the slots
recorded every second:

- ``T_reform``: seconds after the failure from which every alive follower stays within ε of
  its *final* slot (the leader's position plus the follower's offset at the end of the run)
  to the end;
- ``T_bound``: the travel-time bound, the largest over the survivors of ``‖position at the
  failure − final slot‖ / max_speed``;
- ``ratio`` = ``T_reform / T_bound`` (the issue's target: ≤ 1.3);
- where the time goes: ``heard``, the seconds after the failure until the last survivor whose
  slot changes hears its new one (its recorded offset changes), and ``travel`` = ``T_reform −
  heard``;
- ``bytes``: the exported leaves of the whole program per device after one round (numpy),
  also at a second, larger ``n`` (``--bytes-n``) to show it does not grow with N.

Variants (``--variants``): ``wait`` (``--set eager=false``: the survivors wait for the
leader's *go*; the default before ``eager`` was) and ``eager`` (``--set eager=true``, the large
scenarios' default: the survivors count their new places from both tips of the V
inward, and fly to their latched slot as soon as they latch it rather than after the leader's
*go*; see :func:`macroswarm.swarm.pattern.stable_ranks`).

Usage (numpy, about 1.5 minutes of wall time per run on the shared 2-core machine)::

    nice python bench/bench_reform_bound.py                         # n=300, seeds 0-2, both
    nice python bench/bench_reform_bound.py --seeds 1 --variants eager --no-write

Writes ``bench/results/reform_bound.md`` and ``.json`` (``--rewrite``: the ``.md`` again from
the ``.json``, without running).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
FRACTION = 0.3
VARIANTS = {"wait": {"eager": False}, "eager": {"eager": True}}


def export_bytes(sim) -> float:
    """Bytes of the exported leaves per device after one evaluated round (numpy)."""
    from macroswarm.sim import Network

    pos = np.asarray(sim.initial_positions)[:1]
    net = Network(pos, float(np.asarray(sim.radius).reshape(-1)[0]))
    st = net.initial_state(sim.program, sensors={"velocity": np.zeros(pos.shape)})
    b, n = pos.shape[:2]
    total = sum(np.asarray(v).nbytes for leaves, _ in st.export.values() for v in leaves)
    return total / (b * n)


def build(n: int, seed: int, fail_at: float, backend: str, over: dict):
    """The scenario's Simulation and run options."""
    from macroswarm.scenarios import get

    sc = get("v-shape-large")
    p = sc.resolve(
        {
            "n": n,
            "failure_fraction": FRACTION,
            "failure_at": fail_at,
            "record_every": 1.0,
            **over,
        }
    )
    p.update(seed=seed, replicas=1, backend=backend)
    return sc.build(p), p


def measure(res, fail_at: float, eps: float, max_speed: float) -> dict:
    """The measurements of the module docstring from one run's recording."""
    t = np.asarray(res.times)
    pos = np.asarray(res.positions)[:, 0]  # (T, N, 3)
    off = np.asarray(res.outputs["offset"])[:, 0]
    lead = np.asarray(res.outputs["leader"])[-1, 0]
    alive = np.asarray(res.alive)[:, 0]
    li = int(np.flatnonzero(lead)[0])
    surv = alive[-1] & ~lead
    i_fail = int(np.flatnonzero(t <= fail_at)[-1])  # the last sample before the removal
    final = pos[:, li : li + 1] + off[-1][None]  # (T, N, 3): the final slots, in time
    err = np.linalg.norm(pos - final, axis=-1)[:, surv]  # (T, M)
    worst = err.max(axis=-1)
    after = t > t[i_fail]
    bad = np.flatnonzero(after & (worst > eps))
    settled = worst[-1] <= eps
    t_reform = (float(t[bad[-1] + 1] - t[i_fail]) if bad.size else 0.0) if settled else math.inf
    dist = np.linalg.norm(pos[i_fail] - final[i_fail], axis=-1)[surv]
    t_bound = float(dist.max() / max_speed)
    # when each survivor whose slot changes hears its new one
    changed = np.linalg.norm(off[-1] - off[i_fail], axis=-1)[surv] > 1e-6
    o = off[:, surv][:, changed]
    differs = np.linalg.norm(o - o[i_fail][None], axis=-1) > 1e-6  # (T, changed)
    differs[: i_fail + 1] = False
    first = np.where(differs.any(0), differs.argmax(0), len(t) - 1)
    heard = t[first] - t[i_fail]
    formed = np.flatnonzero((np.asarray(res.metrics["in_slot"])[:, 0] >= 0.95) & (t <= fail_at))
    return {
        "formed_at": float(t[formed[0]]) if formed.size else None,
        "survivors": int(surv.sum()),
        "T_reform": t_reform,
        "T_bound": t_bound,
        "ratio": t_reform / t_bound,
        "heard_median": float(np.median(heard)) if heard.size else 0.0,
        "heard_max": float(heard.max()) if heard.size else 0.0,
        "travel": t_reform - (float(heard.max()) if heard.size else 0.0),
        "moved_max": float(dist.max()),
        "final_worst_error": float(worst[-1]),
    }


def run_one(n: int, seed: int, variant: str, fail_at: float, after: float, backend: str) -> dict:
    (sim, run), p = build(n, seed, fail_at, backend, VARIANTS[variant])
    t0 = time.perf_counter()
    res = sim.run(fail_at + after, **run)
    wall = time.perf_counter() - t0
    out = {"n": n, "seed": seed, "variant": variant, "backend": backend, "fail_at": fail_at}
    out.update(measure(res, fail_at, p["eps"], p["max_speed"]))
    out["bytes"] = export_bytes(sim)
    out["wall_s"] = wall
    return out


NOTES = """
## Where the time above the bound went, and the change

Waiting for the go, survivors fly straight at top speed once they have a new slot (`travel` =
`T_bound` within a second or two: neither the approach near the slot nor detours cost
anything); the whole excess is the wait before they hear it, 190–277 s at 300 drones for a
245-s bound. The tree is about H ≈ 25 hops high (a 4.5-km arm, 200 m range), and the steps
of `stable_ranks` with `keep_order` are each a trip along it: the count's drop up to the
leader (H, after the 5-s message retention), `settle` (10 s), the new epoch down (H), the
survivors' counting along the one chain from the first arm's tip through the leader to the
second's (about 2H, after the epoch reaches the first tip), the permutation check up, the
freeze down, the latches up and the *go* down (H each): about 15 s + 7H.

`eager` (`TreeRanked(keep_order=True, eager=True)`, `--set eager=true`):

- each arm is counted from its own tip inward (the second arm's places counted down from the
  leader's count; one message, the arms told apart by a local `floor` of the ranks): the
  tips' counts are exact as soon as the epoch reaches them;
- the counts never drop within an epoch (`compact_ranks(monotone=True)`: no count is ever too
  large, so once exact it stays exact while the holders move), so the survivors can fly
  before everyone has latched;
- a survivor flies to its compacted slot as soon as it has counted it in an open epoch, if
  the leader saw every follower settled when the epoch opened (a sum of "settled" flags up
  the tree: the spurious epochs of the initial fly-out move nobody) and for the leader's
  *steady* count (the count once it stayed the same for 5 rounds: it jumps while the
  survivors fly, and the slots with it), and to its latched slot as soon as it latches; the
  *go* stays what makes it the slot of record.

The tips then hear their slot about 15 s + 2H after the failure (59–69 s), and the excess
over the bound drops from 0.83–1.13 × to 0.26–0.27 ×; the final slots are the same
(the same compacted ranks), and the initial formation is the same to within a second.
Messages stay O(K): 16 bytes more per device at any N (the settled count, the steady count).

Tried on the way (seed 0, 300 drones): the early flight without the "settled" gate moved the
swarm to wrong slots at every spurious epoch of the fly-out, and the V never formed (in_slot
≤ 0.03 at 1 100 s); with the gate but for the leader's current count, the tips' slots
jumped with it (a tip's rank 78–116 within 10 s, later 55–148) and the survivors flew
detours: ratio 1.48, `travel` 298 s for a 245-s bound.

At 49 drones (seed 0, 30 % removed at 500 s; `tests/swarm/test_eager_reform.py` and an ad-hoc
run), where the fixed 15 s dominate a short bound: V 93 → 62 s (bound 43 s), line 64 → 45 s
(bound 29 s), ring (`circle-large`) 50 → 30 s (bound 10 s); the same final slots and the
same initial formation in each.
"""


def table(rows: list[dict], bytes_rows: list[dict], command: str) -> str:
    lines = [
        "# Large V re-forming after 30 % failures, against the travel-time bound "
        "(`bench/bench_reform_bound.py`)",
        "",
        "`v-shape-large` (paper geometry: 150 m lattice, 200 m range, 5.5 m/s, V 30 m / 90°, "
        "ε = 2 m, `tree` allocation with `keep_order`, `settle` = 10 s, static leader; the "
        "devices are not told N), 30 % of the drones removed (never the leader) once formed. "
        "`T_reform`: s after the failure until every alive follower stays within ε of its "
        "final slot; `T_bound`: max over survivors of ‖position at the failure − final slot‖ "
        "/ max_speed; `heard`: s until the last survivor whose slot changes hears its new one "
        "(median / max); `travel` = `T_reform` − max `heard`. Simulated time: the numbers do "
        "not depend on the machine's load.",
        "",
        "```bash",
        command,
        "```",
        "",
        "| n | seed | variant | formed at, s | survivors | T_reform, s | T_bound, s "
        "| **ratio** | heard median / max, s | travel, s | bytes / device |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['n']} | {r['seed']} | {r['variant']} | {r['formed_at']} | {r['survivors']} "
            f"| {r['T_reform']:.0f} | {r['T_bound']:.0f} | **{r['ratio']:.2f}** "
            f"| {r['heard_median']:.0f} / {r['heard_max']:.0f} | {r['travel']:.0f} "
            f"| {r['bytes']:.0f} |"
        )
    if bytes_rows:
        lines += ["", "Bytes of the export per device (one round, numpy):", ""]
        lines += ["| n | variant | bytes / device |", "|---|---|---|"]
        lines += [f"| {b['n']} | {b['variant']} | {b['bytes']:.0f} |" for b in bytes_rows]
    return "\n".join(lines) + "\n" + NOTES


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=300)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--fail-at", type=float, default=1300.0)
    ap.add_argument("--after", type=float, default=700.0)
    ap.add_argument("--backend", default="numpy", choices=("numpy", "jax"))
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--bytes-n", type=int, nargs="*", default=[1000])
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument(
        "--rewrite", action="store_true", help="rewrite the .md from the .json (no runs)"
    )
    args = ap.parse_args()
    if args.rewrite:
        from macroswarm.files import atomic

        saved = json.loads((RESULTS / "reform_bound.json").read_text(encoding="utf-8"))
        with atomic(RESULTS / "reform_bound.md") as tmp:
            Path(tmp).write_text(
                table(saved["runs"], saved["bytes"], saved["command"]), encoding="utf-8"
            )
        return
    if hasattr(os, "nice"):
        os.nice(5)
    rows = []
    for variant in args.variants:
        for seed in range(args.seeds):
            r = run_one(args.n, seed, variant, args.fail_at, args.after, args.backend)
            rows.append(r)
            print(json.dumps(r), flush=True)
    bytes_rows = []
    for n in args.bytes_n:
        for variant in args.variants:
            (sim, _), _ = build(n, 0, args.fail_at, "numpy", VARIANTS[variant])
            bytes_rows.append({"n": n, "variant": variant, "bytes": export_bytes(sim)})
    command = "nice python bench/bench_reform_bound.py " + " ".join(
        f"--n {args.n} --seeds {args.seeds} --fail-at {args.fail_at:g} --after {args.after:g} "
        f"--backend {args.backend} --variants {' '.join(args.variants)}".split()
    )
    text = table(rows, bytes_rows, command)
    print(text)
    if args.no_write:
        return
    from macroswarm.files import atomic, write_json

    RESULTS.mkdir(exist_ok=True)
    with atomic(RESULTS / "reform_bound.md") as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
    write_json(
        RESULTS / "reform_bound.json", {"command": command, "runs": rows, "bytes": bytes_rows}
    )


if __name__ == "__main__":
    main()
