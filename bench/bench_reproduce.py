"""Time ``macroswarm reproduce lmcs2025`` per experiment family: device-rounds/s and peak RSS.

Usage: ``nice python bench/bench_reproduce.py [--subset quick|tiny|full] [--preset paper]
[--backend jax|numpy] [--out DIR]`` → ``bench/results/reproduce-<preset>-<subset>.json`` and
``.md``. A device-round is one device's round: cells × seeds × N × duration / dt.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import tempfile
import time
from pathlib import Path

from macroswarm.experiments.lmcs2025 import studies
from macroswarm.experiments.reproduce import reproduce

RESULTS = Path(__file__).resolve().parent / "results"


def devices(st) -> int:
    """Devices of one replica of a study's first cell."""
    from macroswarm.experiments.batching import build_cell

    cell = st.experiment.cells()[0]
    sim, _, _ = build_cell(st.experiment.scenario, cell.params, [0], "numpy", 1.0)
    return sim.n


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--subset", default="quick", choices=("tiny", "quick", "full"))
    ap.add_argument("--preset", default="paper", choices=("paper", "artifact"))
    ap.add_argument("--backend", default="jax", choices=("jax", "numpy"))
    ap.add_argument("--out", default=None, help="reproduction folder (default: a temporary one)")
    a = ap.parse_args(argv)
    out = Path(a.out or tempfile.mkdtemp(prefix="bench-reproduce-"))
    t0 = time.perf_counter()
    summary = reproduce(
        preset=a.preset, subset=a.subset, out=out, backend=a.backend, progress=sys.stderr
    )
    wall = time.perf_counter() - t0
    rows = []
    for st in studies(a.preset, a.subset, a.backend):
        s = summary["studies"][st.name]
        rounds = len(st.experiment.cells()) * st.experiment.seeds * devices(st)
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
    result = {
        "preset": a.preset,
        "subset": a.subset,
        "backend": a.backend,
        "wall_s": round(wall, 1),
        "simulation_s": summary["run_s"],
        "figures_and_report_s": round(wall - summary["run_s"], 1),
        "peak_rss_mb": round(peak_mb, 1),
        "studies": rows,
    }
    RESULTS.mkdir(exist_ok=True)
    stem = RESULTS / f"reproduce-{a.preset}-{a.subset}"
    stem.with_suffix(".json").write_text(json.dumps(result, indent=1))
    lines = [
        f"# reproduce lmcs2025 --preset {a.preset} --{a.subset} ({a.backend})",
        "",
        f"wall {result['wall_s']} s (simulation {result['simulation_s']} s), peak RSS "
        f"{result['peak_rss_mb']} MB",
        "",
        "| study | cells × seeds | wall s | device-rounds/s |",
        "|---|---|---|---|",
    ]
    for r in rows:
        rate = "—" if r["device_rounds_per_s"] is None else f"{r['device_rounds_per_s']:.3g}"
        lines.append(f"| {r['study']} | {r['cells']} × {r['seeds']} | {r['wall_s']:.1f} | {rate} |")
    stem.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
