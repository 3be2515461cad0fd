"""Pinned results: every registered scenario and the lib blocks, recomputed and compared.

``python tests/golden/pin.py`` (re)writes ``pinned.npz`` from the current code; the test in
``test_pinned.py`` recomputes the same arrays and compares them. Re-pin only when a result
changes on purpose, and say why in the commit message.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
PINNED = HERE / "pinned.npz"
DURATION = 20.0
"""Simulated seconds per scenario: short, but past every scenario's first rounds."""


def scenario_arrays(name: str, backend: str = "numpy") -> dict[str, np.ndarray]:
    """The samples and metrics of scenario ``name`` at its defaults, seed 0, one replica."""
    from macroswarm.scenarios import get

    sc = get(name)
    params = sc.resolve({})
    settings = {"seed": 0, "replicas": 1, "duration": DURATION, "backend": backend}
    sim, run_kwargs = sc.build({**params, **settings})
    run_kwargs = {k: v for k, v in dict(run_kwargs).items() if k not in (*settings, "out")}
    every = float(run_kwargs.get("record_every") or sim.dt)
    duration = max(every, round(DURATION / every) * every)
    with tempfile.TemporaryDirectory() as tmp:
        result = sim.run(duration=duration, **run_kwargs, out=Path(tmp) / "run")
        out = {"positions": np.asarray(result.positions), "alive": np.asarray(result.alive)}
        for k, v in result.outputs.items():
            out[f"out.{k}"] = np.asarray(v)
        for k, v in result.metrics.items():
            out[f"metric.{k}"] = np.asarray(v)
    return {f"{name}/{k}": v for k, v in out.items()}


def lib_arrays(backend: str = "numpy") -> dict[str, np.ndarray]:
    """Outputs of the general blocks on a fixed random network, sync and random schedules."""
    from macroswarm.core import mid, sense
    from macroswarm.lib import C, G, S, broadcast, count_in, gradient, gradient_classic, timer
    from macroswarm.sim import Network

    xy = np.random.default_rng(3).uniform(0.0, 10.0, size=(60, 2))  # fixed, independent of sim
    net = Network(np.concatenate([xy, np.zeros((60, 1))], axis=1), 2.5)
    src = lambda: mid() == 0  # noqa: E731
    programs = {
        "gradient": lambda: gradient(src()),
        "gradient_classic": lambda: gradient_classic(src()),
        "G_max": lambda: G(src(), mid() * 1.0, lambda v: v + 1.0),
        "broadcast": lambda: broadcast(src(), mid() * 2.0 + 1.0),
        "C_sum": lambda: C(gradient(src()), "sum", 1.0),
        "S": lambda: S(3.0),
        "count_in": lambda: count_in(src()),
        "timer": lambda: timer(5.0),
        "sense": lambda: gradient(sense("position")[..., 0] < 1.0),
    }
    out = {}
    for name, prog in programs.items():
        for schedule in ("sync", "random"):
            r = net.run(prog, 30, schedule=schedule, seed=7, backend=backend)
            out[f"lib/{name}/{schedule}"] = np.asarray(r.outputs)
    return out


def all_arrays(backend: str = "numpy") -> dict[str, np.ndarray]:
    from macroswarm.scenarios import scenarios

    out = lib_arrays(backend)
    for name, sc in scenarios().items():
        if "large" not in sc.tags:  # thousands of drones: benchmarked, not pinned
            out.update(scenario_arrays(name, backend))
    return out


if __name__ == "__main__":
    arrays = all_arrays()
    np.savez_compressed(PINNED, **arrays)
    print(f"wrote {PINNED}: {len(arrays)} arrays, {PINNED.stat().st_size / 1e3:.0f} kB")
