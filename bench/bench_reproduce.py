"""Time ``macroswarm reproduce lmcs2025``: per study and per batch, compilation apart; peak RSS.

Usage: ``nice python bench/bench_reproduce.py [--subset quick|tiny|full] [--preset paper]
[--backend jax|numpy] [--threads N] [--max-replicas B] [--warm DIR] [--before FILE] [--out DIR]`` →
``bench/results/reproduce-<preset>-<subset>.json`` and ``.md``.

Cold by default: JAX's persistent compilation cache goes to a new empty folder (``--warm DIR``
uses DIR: run twice with the same DIR, the second run is warm and writes ``...-warm.*``). A
device-round is one device's round: cells × seeds × N × duration / dt. Per batch: wall, XLA
compilation (tracing, lowering and backend compile, attributed to the batch's thread through
``jax.monitoring``) and the run (wall − compilation). ``--before FILE``: a previous result to
print next to this one. The extrapolation to the full preset uses each family's measured run
rate (device-rounds per second of run, at the quick run's batch sizes) and compile time per
batch, times the full preset's device-rounds and batches (planned, not run).
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def devices(scenario: str, params: dict) -> int:
    """Devices of one replica of a cell."""
    from macroswarm.experiments.sweeps.batching import build_cell

    sim, _, _ = build_cell(scenario, params, [0], "numpy", 1.0)
    return sim.n


class BatchClock:
    """Records wall and compile seconds per batch from the runner's results (each batch
    measures its own compilation, in its thread or worker process: ``run_batch``)."""

    def __init__(self) -> None:
        self.batches: list[dict] = []

    def wrap(self, results):
        def timed(runner):
            for spec, res, err in results(runner):
                if res is not None:
                    n = devices(spec.scenario, spec.cells[0].params)
                    self.batches.append(
                        {
                            "scenario": spec.scenario,
                            "cells": [c.key for c in spec.cells],
                            "replicas": spec.replicas,
                            "devices": n,
                            "duration": spec.duration,
                            "capacity": spec.capacity,
                            "wall_s": round(res["wall_s"], 2),
                            "compile_s": round(res.get("compile_s", 0.0), 2),
                            "device_rounds": spec.replicas * n * spec.duration,
                        }
                    )
                yield spec, res, err

        return timed


def full_plan(preset: str, backend: str) -> list[dict]:
    """The full preset's batches (planned on numpy probes, not run): family, B, N, duration."""
    from macroswarm.experiments.reproduce.lmcs2025.studies import studies
    from macroswarm.experiments.sweeps.batching import plan_jobs

    sts = studies(preset, "full", backend)
    planned, _ = plan_jobs([(s.experiment, s.experiment.cells(), s.capacity) for s in sts])
    fam = {}
    for i, s in enumerate(sts):
        for c in s.experiment.cells():
            fam.setdefault(c.key, (i, s.family))
    out = []
    for spec, owners in planned:
        first = next(iter(owners))
        n = devices(spec.scenario, spec.cells[0].params)
        out.append(
            {
                "family": fam[first][1],
                "replicas": spec.replicas,
                "devices": n,
                "device_rounds": spec.replicas * n * spec.duration,
            }
        )
    return out


def extrapolate(batches: list[dict], fam_of: dict[str, str], full: list[dict]) -> dict:
    """Full-preset estimate from the measured batches: per family run rate and compile."""
    rate: dict[str, list[float]] = collections.defaultdict(lambda: [0.0, 0.0, 0.0, 0])
    for b in batches:
        f = fam_of[b["cells"][0]]
        r = rate[f]
        r[0] += b["device_rounds"]
        r[1] += max(b["wall_s"] - b["compile_s"], 1e-9)
        r[2] += b["compile_s"]
        r[3] += 1
    fams: dict[str, dict] = {}
    for b in full:
        f = b["family"]
        d = fams.setdefault(f, {"batches": 0, "device_rounds": 0.0})
        d["batches"] += 1
        d["device_rounds"] += b["device_rounds"]
    total = 0.0
    for f, d in fams.items():
        dr, run_s, comp_s, nb = rate[f]
        d["run_rate"] = dr / run_s
        d["compile_per_batch_s"] = comp_s / max(nb, 1)
        compile_s = d["batches"] * d["compile_per_batch_s"]
        d["estimate_s"] = d["device_rounds"] / d["run_rate"] + compile_s
        total += d["estimate_s"]
    return {"families": fams, "serial_s": total}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--subset", default="quick", choices=("tiny", "quick", "full"))
    ap.add_argument("--preset", default="paper", choices=("paper", "artifact"))
    ap.add_argument("--backend", default="jax", choices=("jax", "numpy"))
    ap.add_argument("--threads", type=int, default=None, help="batches at once (reproduce's)")
    ap.add_argument("--in-process", action="store_true", help="threads, not worker processes")
    ap.add_argument("--max-replicas", type=int, default=None, help="replicas per batch at most")
    ap.add_argument("--warm", default=None, help="JAX compilation cache folder to (re)use")
    ap.add_argument("--before", default=None, help="a previous result (JSON) to compare with")
    ap.add_argument("--no-extrapolation", action="store_true")
    ap.add_argument("--out", default=None, help="reproduction folder (default: a temporary one)")
    a = ap.parse_args(argv)
    warm = bool(a.warm) and Path(a.warm).is_dir() and any(Path(a.warm).iterdir())
    os.environ["MACROSWARM_JAX_CACHE"] = a.warm or tempfile.mkdtemp(prefix="bench-jax-cache-")
    from macroswarm.experiments.reproduce.driver import reproduce
    from macroswarm.experiments.reproduce.lmcs2025.studies import studies
    from macroswarm.experiments.sweeps import runners

    clock = BatchClock()
    runners.LocalRunner.results = clock.wrap(runners.LocalRunner.results)
    out = Path(a.out or tempfile.mkdtemp(prefix="bench-reproduce-"))
    t0 = time.perf_counter()
    summary = reproduce(
        preset=a.preset,
        subset=a.subset,
        out=out,
        backend=a.backend,
        threads=a.threads,
        processes=not a.in_process,
        progress=sys.stderr,
        max_replicas=a.max_replicas,
    )
    wall = time.perf_counter() - t0
    sts = studies(a.preset, a.subset, a.backend)
    fam_of = {c.key: s.family for s in sts for c in s.experiment.cells()}
    rows = []
    for st in sts:
        s = summary["studies"][st.name]
        cells = st.experiment.cells()
        rounds = len(cells) * st.experiment.seeds * devices(st.experiment.scenario, cells[0].params)
        rounds *= st.experiment.duration  # dt = 1 s everywhere
        rows.append(
            {
                "study": st.name,
                "family": st.family,
                "cells": s["cells"],
                "seeds": st.experiment.seeds,
                "wall_s": s["wall_s"],
                "device_rounds": rounds,
                "device_rounds_per_s": rounds / max(s["wall_s"], 1e-9) if s["batches"] else None,
            }
        )
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    # the largest worker process (batches run in worker processes by default on JAX)
    child_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    result = {
        "preset": a.preset,
        "subset": a.subset,
        "backend": a.backend,
        "threads": a.threads,
        "in_process": a.in_process,
        "max_replicas": a.max_replicas,
        "cache": "warm" if warm else "cold",
        "wall_s": round(wall, 1),
        "simulation_s": summary["run_s"],
        "figures_and_report_s": round(wall - summary["run_s"], 1),
        "compile_s": round(sum(b["compile_s"] for b in clock.batches), 1),
        "peak_rss_mb": round(peak_mb, 1),
        "peak_rss_worker_mb": round(child_mb, 1),
        "load_average_1min": round(os.getloadavg()[0], 2),
        "studies": rows,
        "batches": clock.batches,
    }
    if a.subset == "quick" and not a.no_extrapolation:
        result["full_extrapolation"] = extrapolate(
            clock.batches, fam_of, full_plan(a.preset, a.backend)
        )
    RESULTS.mkdir(exist_ok=True)
    stem = RESULTS / (f"reproduce-{a.preset}-{a.subset}" + ("-warm" if warm else ""))
    lines = render(a, result, json.loads(Path(a.before).read_text()) if a.before else None)
    stem.with_suffix(".json").write_text(json.dumps(result, indent=1))
    stem.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


def render(a: argparse.Namespace, r: dict, before: dict | None) -> list[str]:
    """The Markdown table (and the before column when given)."""
    lines = [
        f"# reproduce lmcs2025 --preset {a.preset} --{a.subset} ({a.backend}, {r['cache']} "
        f"compilation cache, threads {a.threads or 'default'}, max replicas per batch "
        f"{a.max_replicas or 'default'})",
        "",
        f"wall {r['wall_s']} s (simulation {r['simulation_s']} s, of which XLA compilation "
        f"{r['compile_s']} s summed over the batches' threads), peak RSS {r['peak_rss_mb']} MB "
        f"(the largest worker process: {r.get('peak_rss_worker_mb', 0)} MB); "
        f"1-min load average at the end {r['load_average_1min']} on 2 cores shared with "
        "other work",
    ]
    if before:
        lines.append(
            f"\nbefore: wall {before['wall_s']} s, peak RSS {before['peak_rss_mb']} MB "
            "(the previous run of this benchmark)"
        )
    old = {s["study"]: s for s in before["studies"]} if before else {}
    lines += [
        "",
        "Per study (a batch shared by studies is split between them by replicas; with threads, "
        "studies overlap, so the walls add up to more than the total):",
        "",
        "| study | cells × seeds | wall s | device-rounds/s |"
        + (" before wall s | before device-rounds/s |" if before else ""),
        "|---|---|---|---|" + ("---|---|" if before else ""),
    ]
    for s in r["studies"]:
        rate = "—" if s["device_rounds_per_s"] is None else f"{s['device_rounds_per_s']:.3g}"
        row = f"| {s['study']} | {s['cells']} × {s['seeds']} | {s['wall_s']:.1f} | {rate} |"
        if before and s["study"] in old:
            o = old[s["study"]]
            row += f" {o['wall_s']:.1f} | {o['device_rounds_per_s']:.3g} |"
        lines.append(row)
    lines += [
        "",
        "Per batch:",
        "",
        "| scenario | B | N | capacity | wall s | compile s | run s | run device-rounds/s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for b in r["batches"]:
        run = max(b["wall_s"] - b["compile_s"], 1e-9)
        lines.append(
            f"| {b['scenario']} | {b['replicas']} | {b['devices']} | {b['capacity']} | "
            f"{b['wall_s']:.1f} | {b['compile_s']:.1f} | {run:.1f} | "
            f"{b['device_rounds'] / run:.3g} |"
        )
    ex = r.get("full_extrapolation")
    if ex:
        lines += [
            "",
            "Full preset, extrapolated from this run (each family's run rate and compile time "
            "per batch, times the full preset's device-rounds and planned batches; one batch "
            "at a time — two threads overlap at best to about half):",
            "",
            "| family | batches | device-rounds | run rate /s | compile s/batch | estimate s |",
            "|---|---|---|---|---|---|",
        ]
        for f, d in ex["families"].items():
            lines.append(
                f"| {f} | {d['batches']} | {d['device_rounds']:.3g} | {d['run_rate']:.3g} | "
                f"{d['compile_per_batch_s']:.1f} | {d['estimate_s']:.0f} |"
            )
        lines.append(
            f"\nserial estimate {ex['serial_s'] / 3600:.1f} h; with 2 threads ≥ "
            f"{ex['serial_s'] / 7200:.1f} h"
        )
    return lines


if __name__ == "__main__":
    sys.exit(main())
