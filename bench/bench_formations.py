"""Formations at scale: the ``tree`` allocation (O(K) messages) against ``id`` (O(N)).

Cases (each in its own subprocess, so that peak RSS is the case's own):

* ``v-shape-large`` (paper geometry: 150 m lattice, 200 m range, 30 m slots, 20 km/h) at
  N = 1 000 (JAX and numpy) and N = 10 000 (JAX): time to form (first sample with ≥ 95 % of the
  followers within ε = 2 × confidence), wall time per simulated second (steady: a second,
  identical run after the compiling one on JAX), device-rounds per second, bytes per export
  (the exported leaves' bytes per device, from one evaluated round), peak RSS;
* ``circle-large`` (the ring through its leader) and ``line-large`` at N = 1 000 (JAX), to form;
* the paper's 49-drone V at B = 80 (JAX), ``tree`` vs ``id``: µs per device-round, steady.

Usage: ``nice python bench/bench_formations.py [--quick]`` → ``bench/results/formations.md``
(and ``.json``). ``--quick`` shortens every run (for a smoke test). ``--case "V 49 B=80 id"``
(repeatable) runs only the named cases and prints their rows without touching the results
files: e.g. the paper's 49-drone V at B = 80, steady, alone (about a minute). Every row also
gives the process CPU time per device-round, steadier than wall time on a shared machine.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"


def export_bytes(sim) -> float:
    """Bytes of the exported leaves per device after one evaluated round (numpy)."""
    import numpy as np

    from macroswarm.sim import Network

    pos = np.asarray(sim.initial_positions)[:1]
    net = Network(pos, float(np.asarray(sim.radius).reshape(-1)[0]))
    st = net.initial_state(sim.program, sensors={"velocity": np.zeros(pos.shape)})
    export = st.export
    b, n = pos.shape[:2]
    total = sum(np.asarray(v).nbytes for leaves, _ in export.values() for v in leaves)
    return total / (b * n)


def run_case(spec: dict) -> dict:
    """One case, in this process: returns its measurements."""
    import numpy as np

    from macroswarm.scenarios import get

    sc = get(spec["scenario"])
    over = {k: v for k, v in spec.get("set", {}).items()}
    p = sc.resolve(over)
    p.update(seed=0, replicas=spec.get("replicas", 1), backend=spec["backend"])
    sim, run = sc.build(p)
    run = {**run, "record_every": spec["record_every"]}
    duration = float(spec["duration"])
    out: dict = {"case": spec["name"], "backend": spec["backend"], "n": sim.n}
    out["bytes_per_export"] = export_bytes(sim)
    t0, c0 = time.perf_counter(), time.process_time()

    def note(msg: str) -> None:  # progress on stderr (the long cases run for most of an hour)
        print(f"[{time.perf_counter() - t0:7.1f} s] {msg}", file=sys.stderr, flush=True)

    def chunk_done(c: dict) -> None:
        m = {k: float(np.asarray(v)[-1].mean()) for k, v in c["metrics"].items()}
        note(
            f"simulated {float(c['times'][-1]):.0f} / {duration:.0f} s, in_slot "
            f"{m['in_slot']:.3f}, placed {m.get('placed', float('nan')):.3f}, lost "
            f"{m.get('lost', float('nan')):.0f}"
        )

    run.update(chunk=spec.get("chunk"), on_event=note, on_chunk=chunk_done)
    res = sim.run(duration, **run)
    first = time.perf_counter() - t0
    wall, cpu = first, time.process_time() - c0
    if spec["backend"] == "jax" and spec.get("steady", True):
        t0, c0 = time.perf_counter(), time.process_time()  # the same Simulation: its
        res = sim.run(duration, **run)  # compiled scan is reused
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    in_slot = np.asarray(res.metrics["in_slot"]).mean(axis=1)
    times = np.asarray(res.times)
    formed = np.nonzero(in_slot >= 0.95)[0]
    out.update(
        duration_s=duration,
        first_run_wall_s=first,
        wall_s=wall,
        wall_per_sim_s=wall / duration,
        sim_s_per_wall_s=duration / wall,
        device_rounds_per_s=sim.n * p["replicas"] * duration / wall,
        us_per_device_round=1e6 * wall / (sim.n * p["replicas"] * duration),
        cpu_us_per_device_round=1e6 * cpu / (sim.n * p["replicas"] * duration),
        time_to_form_s=float(times[formed[0]]) if formed.size else None,
        final_in_slot=float(in_slot[-1]),
        peak_rss_mib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    )
    return out


def cases(quick: bool) -> list[dict]:
    q = 0.1 if quick else 1.0
    v = "v-shape-large"

    def case(name, backend, duration, replicas=1, steady=True, chunk=None, scenario=v, **over):
        return {"name": name, "scenario": scenario, "backend": backend, "set": over,
                "duration": duration * q, "record_every": 20.0, "replicas": replicas,
                "steady": steady, "chunk": chunk}  # fmt: skip

    return [
        case("V N=1000 tree", "jax", 3200, steady=False, n=1000),
        case("V N=1000 tree", "numpy", 400, n=1000),
        case("V N=10000 tree", "jax", 100, steady=False, n=10000),
        case("V N=1000 id", "jax", 200, steady=False, n=1000, allocation="id"),
        case("V N=1000 id", "numpy", 60, n=1000, allocation="id"),
        case("ring N=1000 tree", "jax", 3000, steady=False, scenario="circle-large", n=1000),
        case("line N=1000 tree", "jax", 3500, steady=False, scenario="line-large", n=1000),
        case("V 49 B=80 tree", "jax", 600, replicas=80, n=49),
        case("V 49 B=80 id", "jax", 600, replicas=80, n=49, allocation="id"),
        # the 10 000-drone V until it forms (paper geometry: arms ~150 km; long, run it alone
        # with --case "V N=10000 tree, to form")
        # chunks of 200 s: a capacity growth redoes one chunk (~20 s of wall time), not 1/20
        # of the run (chunks of 500 s: 9 growths cost ~540 s of a 2 000-s first half)
        case("V N=10000 tree, to form", "jax", 30000, steady=False, chunk=10, n=10000),
        case(
            "V N=10000 tree, unit disk, to form",
            "jax",
            30000,
            steady=False,
            chunk=25,
            n=10000,
            adaptive_range=0,
        ),  # fmt: skip
    ]


def fmt(x, spec: str = ".3g") -> str:
    return "—" if x is None else format(x, spec)


def table(rows: list[dict]) -> str:
    head = (
        "| case | backend | N·B | time to form (s) | final in_slot | wall s / sim s | "
        "sim s / wall s | device-rounds/s | µs / device-round | CPU µs / device-round | "
        "bytes / export | peak RSS (MiB) | wall (s, first run) |\n|" + "---|" * 13 + "\n"
    )
    body = ""
    for r in rows:
        if "error" in r:
            body += f"| {r['case']} | {r['backend']} | error: {r['error'][:80]} |\n"
            continue
        body += (
            f"| {r['case']} | {r['backend']} | {r['n'] * r.get('replicas', 1)} | "
            f"{fmt(r['time_to_form_s'], '.0f')} | {r['final_in_slot']:.3f} | "
            f"{r['wall_per_sim_s']:.4f} | {r['sim_s_per_wall_s']:.1f} | "
            f"{r['device_rounds_per_s']:.3g} | {r['us_per_device_round']:.3f} | "
            f"{fmt(r.get('cpu_us_per_device_round'), '.3f')} | "
            f"{fmt(r['bytes_per_export'], '.0f')} | {r['peak_rss_mib']:.0f} | "
            f"{r['first_run_wall_s']:.1f} |\n"
        )
    return head + body


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs (smoke test)")
    ap.add_argument("--spec", help=argparse.SUPPRESS)  # internal: run one case, print JSON
    ap.add_argument("--only", help="run only the cases whose name contains this")
    ap.add_argument(
        "--case",
        action="append",
        metavar="NAME",
        help="run only this case ('NAME [backend]', e.g. 'V 49 B=80 id'); repeatable; prints "
        "the rows, leaves the results files alone",
    )
    ap.add_argument(
        "--duration", type=float, help="with --case: simulated seconds instead of the case's"
    )
    args = ap.parse_args()
    if args.spec:
        spec = json.loads(args.spec)
        print("RESULT " + json.dumps(run_case(spec)))
        return
    specs = cases(args.quick)
    if args.case:
        known = {s["name"]: s for s in specs} | {f"{s['name']} {s['backend']}": s for s in specs}
        bad = [c for c in args.case if c not in known]
        if bad:
            raise SystemExit(f"unknown case(s) {bad}; known: {sorted(known)}")
        specs = [known[c] for c in args.case]
        if args.duration is not None:
            if not args.duration > 0 or args.duration == float("inf"):
                raise SystemExit(
                    f"--duration must be a positive number of seconds, got {args.duration}"
                )
            specs = [{**sp, "duration": args.duration} for sp in specs]
    if not args.case:  # the long formation case runs only when named
        specs = [s for s in specs if not s["name"].endswith(", to form")]
    rows = []
    for spec in specs:
        if args.only and args.only not in spec["name"]:
            continue
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, __file__, "--spec", json.dumps(spec)],
            stdout=subprocess.PIPE,
            stderr=None if args.case else subprocess.PIPE,  # a named case shows its progress
            text=True,
            env=os.environ.copy(),
        )
        line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")]
        if line:
            r = json.loads(line[-1][7:])
            r["replicas"] = spec.get("replicas", 1)
        else:
            r = {
                "case": spec["name"],
                "backend": spec["backend"],
                "error": proc.stderr.strip().splitlines()[-1] if proc.stderr else "?",
            }
        rows.append(r)
        print(
            f"{spec['name']} [{spec['backend']}] {time.perf_counter() - t0:.0f} s: {r}", flush=True
        )
    if args.case:
        print(table(rows))
        return
    RESULTS.mkdir(exist_ok=True)
    md = RESULTS / "formations.md"
    js = RESULTS / "formations.json"
    tmp_md, tmp_js = md.with_suffix(".md.tmp"), js.with_suffix(".json.tmp")
    old = md.read_text() if md.exists() else ""
    notes = old[old.index("\nMeasured ") :] if "\nMeasured " in old else ""
    tmp_md.write_text(
        "# Formations at scale (bench/bench_formations.py)\n\n"
        + ("Quick (shortened) runs.\n\n" if args.quick else "")
        + table(rows)
        + notes  # the hand-written notes of the last full run are kept
    )
    tmp_js.write_text(json.dumps(rows, indent=1))
    os.replace(tmp_md, md)
    os.replace(tmp_js, js)
    print(table(rows))


if __name__ == "__main__":
    main()
