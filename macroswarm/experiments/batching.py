"""Batching: cells that share a compiled program run as the replicas of ONE Simulation.

Planning (:func:`plan`) builds every cell once, cheaply (numpy, one replica, one tick, to learn
which scenario parameters the program reads), and groups the cells by a structural key: the
program's and the metrics' :func:`~.fingerprint.fingerprint`, the number of devices, the tick,
the round schedule, the actuation mode, the environment, the failure events' structure, the
sensor shapes and the backend. Everything the :class:`~macroswarm.sim.Simulation` takes per
replica — seeds, initial positions, ``radius``, ``max_speed``, ``loss``, ``retention``,
``noise``, failure fraction and time, sensors and ``params=`` values — may differ inside a
group: :func:`merge` concatenates them into one Simulation of B = Σ seeds replicas. So a sweep
over D × P × K runs as one batch (one compilation on JAX), while a sweep over a shape parameter
that the program captured (a V's angle) runs one batch per value.

Because every random draw is keyed by the replica's seed, a cell's numbers do not depend on
the batch it ran in (bit for bit on numpy; tested).

A batch is described by a :class:`BatchSpec` (picklable: names and numbers only) and run by
:func:`run_batch` anywhere — in-process or on a Dask worker, which rebuilds the cells itself.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import __version__
from ..scenarios import RUN_SETTINGS, get
from .fingerprint import TrackedParams, fingerprint
from .grid import Cell, Experiment, digest

MAX_REPLICAS = 512
"""Default cap on the replicas of one batch (a larger group is split; bounds memory)."""


@dataclass(frozen=True)
class CellRun:
    """A cell with its seeds, as one batch needs it (picklable)."""

    key: str
    params: dict[str, Any]
    seeds: tuple[int, ...]
    keep_traces: bool = False


@dataclass(frozen=True)
class BatchSpec:
    """One work unit: cells of one scenario run together as one Simulation.

    Attributes:
        scenario: the scenario's name.
        cells: the cells and their seeds, in replica order.
        duration: simulated seconds.
        backend: ``"numpy"`` or ``"jax"``.
    """

    scenario: str
    cells: tuple[CellRun, ...]
    duration: float
    backend: str

    @property
    def replicas(self) -> int:
        """B: the seeds of all its cells."""
        return sum(len(c.seeds) for c in self.cells)

    @property
    def hash(self) -> str:
        """Content hash of the resolved configuration (scenario, cells, seeds, duration,
        backend, package version): the name of the batch's Parquet part."""
        return digest(
            {
                "scenario": self.scenario,
                "cells": [[c.params, list(c.seeds), c.keep_traces] for c in self.cells],
                "duration": self.duration,
                "backend": self.backend,
                "macroswarm": __version__,
            }
        )

    def alone(self) -> list[BatchSpec]:
        """One batch per cell (to isolate a cell that raises)."""
        return [BatchSpec(self.scenario, (c,), self.duration, self.backend) for c in self.cells]


def build_cell(
    scenario: str, params: dict[str, Any], seeds: Sequence[int], backend: str, duration: float
) -> tuple[Any, dict[str, Any], TrackedParams]:
    """``scenario.build`` for one cell: its Simulation (one replica per seed) and run kwargs."""
    sc = get(scenario)
    p = TrackedParams(
        {
            **params,
            "seed": [int(s) for s in seeds],
            "replicas": len(seeds),
            "backend": backend,
            "duration": duration,
        }
    )
    sim, run_kwargs = sc.build(p)
    run_kwargs = {k: v for k, v in dict(run_kwargs).items() if k not in (*RUN_SETTINGS, "out")}
    return sim, run_kwargs, p


def structure_key(sim: Any, run_kwargs: dict[str, Any], backend: str) -> tuple[str, str]:
    """What must be equal for two cells' Simulations to merge (see the module docstring):
    ``(key, events)``; a cell without failure events merges with cells that have some (it gets
    events of fraction 0)."""
    events = [
        (f.back_at is None, None if f.protected is None else np.asarray(f.protected))
        for f in sim.failures
    ]
    sensors = {k: (v.shape[2:], v.dtype.str) for k, v in sim.consts.items()}
    key = fingerprint(
        {
            "program": sim.program,
            "run": run_kwargs,
            "n": sim.n,
            "dt": sim.dt,
            "schedule": sim.schedule,
            "actuation": sim.actuation,
            "noise_model": sim.noise_model,
            "environment": sim.environment,
            "sensors": sensors,
            "planar": sim.planar,
            "capacity": sim.capacity,
            "search": sim.neighbour_search,
            "backend": backend,
        }
    )
    return key, fingerprint(events) if events else ""


def probe(exp: Experiment, cell: Cell) -> tuple[str, str]:
    """The structural key of ``cell``: build it on numpy with one replica, run one tick with
    its parameters tracked (to learn which ones the program and the metrics read)."""
    seeds = exp.seeds_of(cell)[:1]
    sim, run_kwargs, p = build_cell(exp.scenario, cell.params, seeds, "numpy", exp.duration)
    p.tracking = True
    try:
        kw = {**run_kwargs, "record_every": sim.dt}
        sim.run(duration=sim.dt, **kw)
    finally:
        p.tracking = False
    return structure_key(sim, run_kwargs, exp.backend)


def plan(
    exp: Experiment,
    cells: Sequence[Cell] | None = None,
    *,
    max_replicas: int = MAX_REPLICAS,
    share: bool = True,
) -> tuple[list[BatchSpec], dict[str, str]]:
    """Group the cells into batches.

    Args:
        exp: the experiment.
        cells: the cells to plan (default: all of them).
        max_replicas: replicas per batch at most (a group of cells beyond it is split between
            cells; one cell is never split).
        share: False: one batch per cell (the cell-by-cell baseline).
    Returns:
        (batches, errors): the batches in grid order of their first cell, and the cells whose
        build failed (cell key → message).
    """
    cells = exp.cells() if cells is None else list(cells)
    keyed: dict[str, list[tuple[str, CellRun]]] = {}
    errors: dict[str, str] = {}
    for cell in cells:
        try:
            key, events = probe(exp, cell) if share else (cell.key, "")
        except Exception as e:  # a cell that cannot be built is reported; the others go on
            errors[cell.key] = f"{type(e).__name__}: {e}"
            continue
        run = CellRun(cell.key, cell.params, tuple(exp.seeds_of(cell)), exp.keeps_traces(cell))
        keyed.setdefault(key, []).append((events, run))
    groups: dict[tuple[str, str], list[CellRun]] = {}
    for key, members in keyed.items():
        sigs = [e for e, _ in members if e]
        for events, run in members:  # cells without failure events join the first with some
            groups.setdefault((key, events or (sigs[0] if sigs else "")), []).append(run)
    batches = []
    for members in groups.values():
        part: list[CellRun] = []
        for c in members:
            if part and sum(len(x.seeds) for x in part) + len(c.seeds) > max_replicas:
                batches.append(BatchSpec(exp.scenario, tuple(part), exp.duration, exp.backend))
                part = []
            part.append(c)
        batches.append(BatchSpec(exp.scenario, tuple(part), exp.duration, exp.backend))
    return batches, errors


def _cat(values: list[np.ndarray]) -> np.ndarray:
    return np.concatenate([np.asarray(v) for v in values])


def merge(sims: Sequence[Any]) -> Any:
    """One Simulation whose replicas are those of ``sims`` in order (same structure)."""
    from ..sim import Failures, Simulation

    if len(sims) == 1:
        return sims[0]
    s0 = sims[0]
    failures = []
    ref = max(sims, key=lambda s: len(s.failures))
    for e, f0 in enumerate(ref.failures):
        fr, at, back = [], [], []
        for s in sims:
            if s.failures:  # same events as ref (the structural key says so)
                fr.append(np.broadcast_to(np.asarray(s.failures[e].fraction, float), (s.replicas,)))
                at.append(s._fail[e]["at"])
                back.append(s._fail[e]["back"])
            else:  # no failures: an event that removes nobody
                fr.append(np.zeros(s.replicas))
                at.append(np.zeros(s.replicas))
                back.append(np.full(s.replicas, np.inf))
        failures.append(
            Failures(
                fraction=_cat(fr),
                at=_cat(at),
                back_at=None if f0.back_at is None else _cat(back),
                protected=f0.protected,
            )
        )
    return Simulation(
        s0.program,
        _cat([s.initial_positions for s in sims]),
        replicas=sum(s.replicas for s in sims),
        seed=_cat([s.seeds for s in sims]),
        radius=_cat([s.radius for s in sims]),
        dt=s0.dt,
        schedule=s0.schedule,
        max_speed=_cat([s.max_speed for s in sims]),
        actuation=s0.actuation,
        loss=_cat([s.loss for s in sims]),
        retention=_cat([s.retention for s in sims]),
        noise=_cat([s.noise for s in sims]),
        noise_model=s0.noise_model,
        failures=failures or None,
        environment=s0.environment,
        sensors={k: _cat([s.consts[k] for s in sims]) for k in s0.consts},
        backend=s0.backend,
        capacity=s0.capacity,
        neighbour_search=s0.neighbour_search,
    )


def run_batch(spec: BatchSpec) -> dict[str, Any]:
    """Build the batch's cells, merge them, run, and split the results by cell.

    Returns:
        ``{"hash", "times" (T,), "cells": {key: {"metrics": {name: (T, S)}, "positions":
        (T, S, N, 3) | None, "alive": (T, S, N) | None}}, "wall_s", "replicas"}``.
    """
    t0 = time.perf_counter()
    if spec.backend == "jax":
        from ..core import backend as _backend

        _backend.get("jax")
    built = [
        build_cell(spec.scenario, c.params, c.seeds, spec.backend, spec.duration)
        for c in spec.cells
    ]
    sim = merge([b[0] for b in built])
    run_kwargs = built[0][1]
    result = sim.run(duration=spec.duration, **run_kwargs)
    cells: dict[str, Any] = {}
    off = 0
    traces = any(c.keep_traces for c in spec.cells)
    positions = result.positions if traces else None
    alive = result.alive if traces else None
    for c in spec.cells:
        sl = slice(off, off + len(c.seeds))
        off += len(c.seeds)
        cells[c.key] = {
            "metrics": {k: np.asarray(v)[:, sl] for k, v in result.metrics.items()},
            "positions": None if not c.keep_traces else np.asarray(positions[:, sl]),
            "alive": None if not c.keep_traces else np.asarray(alive[:, sl]),
        }
    return {
        "hash": spec.hash,
        "times": np.asarray(result.times),
        "cells": cells,
        "replicas": spec.replicas,
        "wall_s": time.perf_counter() - t0,
    }


def _other_value(p: Any, v: Any) -> Any:
    """A second valid value of a parameter (None when there is none)."""
    if p.choices:
        rest = [c for c in p.choices if c != v]
        return rest[0] if rest else None
    if p.type is bool:
        return not v
    if p.type in (int, float):
        mid = (p.min + p.max) / 2 if p.min is not None and p.max is not None else v
        if v is None:  # an optional parameter, unset by default (e.g. v-shape's sweep)
            return p.type(mid) if mid is not None else (p.min if p.min is not None else 1)
        for cand in (v * 1.5 + 1, v + 1, mid, v * 0.5, v - 1):
            cand = p.type(cand)
            if cand != v and (p.min is None or cand >= p.min) and (p.max is None or cand <= p.max):
                return cand
    return None


def shareable_params(scenario: str, base: dict[str, Any] | None = None) -> dict[str, bool | None]:
    """Which parameters of ``scenario`` can vary inside one batch (one compiled program).

    Each parameter is moved alone to a second valid value and the two cells' structural keys
    are compared. True: per-replica (shares a batch); False: changes the program or its
    structure (separate batches); None: no second value to try or the build failed.
    """
    exp0 = Experiment(scenario, grid=[{}], base=base or {}, duration=None)
    ref = exp0.cells()[0]
    key0 = probe(exp0, ref)
    sc = get(scenario)
    out: dict[str, bool | None] = {}
    for name, p in sc.params.items():
        v = _other_value(p, ref.params[name])
        if v is None:
            out[name] = None
            continue
        try:
            exp = Experiment(scenario, grid=[{name: v}], base=base or {})
            out[name] = probe(exp, exp.cells()[0])[0] == key0[0]
        except Exception:
            out[name] = None
    return out


__all__ = [
    "BatchSpec",
    "CellRun",
    "MAX_REPLICAS",
    "build_cell",
    "merge",
    "plan",
    "run_batch",
    "shareable_params",
]
