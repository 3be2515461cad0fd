"""How far the survivors move when a formed formation loses 30 % of its drones.

For each case a large formation scenario (``v-shape-large``, ``line-large``, ``circle-large``;
paper geometry, static leader, JAX, seed 0) forms, then ``failure_fraction`` of the drones
(never the leader) are removed at ``failure_at``; the survivors are re-ranked and fly to the
slots of the shape for their number. Per case, from the recorded slot offsets (every 10 s):

- ``moved``: how far each survivor's slot moved (its offset just before the failures against
  the one at the end): median, 90th percentile and maximum, m;
- ``back``: seconds after the failures from which ``in_slot`` (followers within ε = 2 m of
  their slot) stays ≥ 0.95 to the end;
- the final ``in_slot`` and ``lost``, and whether the final slots are exactly the shape's for
  the survivors' number (``exact``).

Variants: the ``tree`` allocation keeping the survivors' order (``keep_order``, the
scenarios' default), the tree re-ranking afresh (``--set keep_order=false``) and the
reference's ``id`` allocation (O(N) messages).

Usage: ``nice python bench/bench_reallocation.py [--quick]`` → ``bench/results/reallocation.md``
(and ``.json``); about 15 minutes on one core, ``--quick`` (49 drones only) about two.
``--case NAME`` (repeatable) runs only the named cases and prints their rows.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"

VARIANTS = {
    "keep_order": {"allocation": "tree", "keep_order": True},
    "fresh": {"allocation": "tree", "keep_order": False},
    "id": {"allocation": "id"},
}


def cases(quick: bool) -> list[dict]:
    """The cases: (scenario, n, failure time, end, variants)."""
    every = tuple(VARIANTS)
    sizes = [
        ("v-shape-large", 49, 500.0, 1200.0, every),
        ("line-large", 49, 500.0, 1200.0, every),
    ]
    if not quick:
        sizes += [
            ("v-shape-large", 200, 1000.0, 2600.0, every),
            ("line-large", 200, 1000.0, 2600.0, every),
            ("circle-large", 200, 1000.0, 2600.0, every),
            # the V of 1 000 forms at ~2 800 s (bench_formations.py); id's O(N) messages
            # would take most of an hour here
            ("v-shape-large", 1000, 3200.0, 6000.0, ("keep_order", "fresh")),
        ]
    out = []
    for scenario, n, at, end, variants in sizes:
        for variant in variants:
            over = VARIANTS[variant]
            out.append(
                {
                    "name": f"{scenario} {n} {variant}",
                    "scenario": scenario,
                    "set": {"n": n, "failure_fraction": 0.3, "failure_at": at, **over},
                    "at": at,
                    "end": end,
                }
            )
    return out


def shape_of(scenario: str, p: dict):
    """The scenario's shape for the resolved parameters (to check the final slots)."""
    from macroswarm.swarm.pattern import Circle, Line, VShape

    if scenario == "v-shape-large":
        return VShape(p["spacing"], math.radians(p["opening"]), p["arms"])
    if scenario == "line-large":
        return Line(p["spacing"])
    if p["anchor"] == "rim":
        return Circle(p["n"] * p["spacing"] / (2 * math.pi), anchor="rim")
    return Circle((p["n"] - 1) * p["spacing"] / (2 * math.pi))


def run_case(spec: dict) -> dict:
    """One case; returns its measurements."""
    from macroswarm.scenarios import get

    sc = get(spec["scenario"])
    p = sc.resolve({**spec["set"], "record_every": 10.0})
    p.update(seed=0, replicas=1, backend="jax")
    sim, run = sc.build(p)
    t0 = time.perf_counter()
    res = sim.run(spec["end"], **run)
    wall = time.perf_counter() - t0
    times = np.asarray(res.times)
    in_slot = np.asarray(res.metrics["in_slot"])[:, 0]
    lost = np.asarray(res.metrics["lost"])[:, 0]
    alive = np.asarray(res.alive)[-1, 0]
    lead = np.asarray(res.outputs["leader"])[-1, 0]
    offsets = np.asarray(res.outputs["offset"])[:, 0]
    before_i = int(np.flatnonzero(times < spec["at"])[-1])
    keep = alive & ~lead
    moved = np.linalg.norm(offsets[-1][keep] - offsets[before_i][keep], axis=-1)
    ok = in_slot >= 0.95
    after = times >= spec["at"]
    bad = np.flatnonzero(after & ~ok)
    back = None
    if ok[-1]:
        back = float(times[bad[-1] + 1] - spec["at"]) if bad.size else 0.0
    # the final slots against the shape's for the survivors' number (a static leader heads
    # north)
    m = int(keep.sum())
    heading = np.array([0.0, 1.0, 0.0])
    want = shape_of(spec["scenario"], p)(np.arange(m), m, heading, np)
    got = offsets[-1][keep]
    key = lambda a: np.lexsort((np.round(a[:, 1], 3), np.round(a[:, 0], 3)))  # noqa: E731
    exact = bool(np.allclose(got[key(got)], want[key(want)], atol=1e-6))
    return {
        "case": spec["name"],
        "survivors": m,
        "formed_before": bool(ok[before_i]),
        "moved_median": float(np.median(moved)),
        "moved_p90": float(np.percentile(moved, 90)),
        "moved_max": float(moved.max()),
        "back_s": back,
        "in_slot_end": float(in_slot[-1]),
        "lost_end": float(lost[-1]),
        "exact": exact,
        "wall_s": wall,
    }


def row(r: dict) -> str:
    back = "—" if r["back_s"] is None else f"{r['back_s']:.0f}"
    return (
        f"| {r['case']} | {r['survivors']} | {'yes' if r['formed_before'] else 'NO'} | "
        f"{r['moved_median']:.0f} / {r['moved_p90']:.0f} / {r['moved_max']:.0f} | {back} | "
        f"{r['in_slot_end']:.2f} | {r['lost_end']:.0f} | {'yes' if r['exact'] else 'no'} | "
        f"{r['wall_s']:.0f} |"
    )


HEADER = (
    "| case | survivors | formed before | moved: median / p90 / max, m | back, s | "
    "in_slot end | lost end | exact slots | wall, s |\n|---|---|---|---|---|---|---|---|---|"
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="49 drones only")
    ap.add_argument("--case", action="append", help="run only this case (repeatable)")
    args = ap.parse_args()
    todo = cases(args.quick and not args.case)
    if args.case:
        todo = [c for c in cases(False) if c["name"] in args.case]
        if not todo:
            raise SystemExit(f"no such case; the cases are: {[c['name'] for c in cases(False)]}")
    rows = []
    print(HEADER)
    for spec in todo:
        r = run_case(spec)
        rows.append(r)
        print(row(r), flush=True)
    if args.case:
        return
    from macroswarm.files import atomic, write_json

    write_json(RESULTS / "reallocation.json", rows)
    text = (
        "# Survivors' moves at a re-allocation (`bench/bench_reallocation.py`)\n\n"
        "30 % of the drones removed once formed; JAX, seed 0, static leader; see the "
        "script's docstring for the columns.\n\n" + HEADER + "\n" + "\n".join(map(row, rows)) + "\n"
    )
    with atomic(RESULTS / "reallocation.md") as tmp:
        Path(tmp).write_text(text)
    print(json.dumps({"written": str(RESULTS / "reallocation.md")}))


if __name__ == "__main__":
    main()
