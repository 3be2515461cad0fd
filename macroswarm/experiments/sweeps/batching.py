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

Cells of several experiments plan together (:func:`plan_jobs`): cells of different sweeps
with the same structure (a reproduction's D × P grid and its failure study of the same shape)
then share one batch, hence one compilation; each sweep gets its own cells' results back.

On JAX a batch can start from a given neighbour capacity (:attr:`BatchSpec.capacity`): XLA's
compile time grows with the capacity and every capacity growth during a run costs a
recompilation (a 7×7 V grew 13 → 20 → 32: three compilations of ~10 s for a run of ~10 s), so a
swarm that contracts into a formation starts with room for all its devices.

A batch is described by a :class:`BatchSpec` (picklable: names and numbers only) and run by
:func:`run_batch` anywhere — in-process or on a Dask worker, which rebuilds the cells itself.
"""

from __future__ import annotations

import hashlib
import threading
import time
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ... import __version__
from ...scenarios import RUN_SETTINGS, get
from ..runs.fingerprint import TrackedParams, fingerprint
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
        capacity: JAX: the neighbour slots per device to start from (self included; an int,
            or ``"all"`` for every device of a replica); None: from the initial topology with
            headroom. Either grows on overflow.
    """

    scenario: str
    cells: tuple[CellRun, ...]
    duration: float
    backend: str
    capacity: int | str | None = None
    group: str = ""
    """The planned group the batch belongs to (cells of one structure): on JAX, batches of one
    group and size run one compiled program (:func:`run_batch`). Not part of :attr:`hash`."""
    program: str = ""
    """Which compiled program the batch runs: its group and size and the simulator's switches
    that its cells turn on (noise, loss and its ring length, failures). Two batches with the
    same value compile the same thing; a runner with several threads avoids starting one while
    the other still compiles (:class:`~.runners.LocalRunner`). Not part of :attr:`hash`."""
    models: tuple[str, ...] = ()
    """Simulator models compiled in although its cells have them at zero (``"noise"``,
    ``"loss"``; :attr:`~macroswarm.sim.Simulation.always_on`): the batch then runs the program
    of the other batches of its group (:func:`plan_jobs`). The same numbers (numpy: bit for
    bit; JAX: up to the rounding of another compiled program); not in :attr:`hash`."""

    @property
    def replicas(self) -> int:
        """B: the seeds of all its cells."""
        return sum(len(c.seeds) for c in self.cells)

    @property
    def hash(self) -> str:
        """Content hash of the resolved configuration (scenario, cells, seeds, duration,
        backend, package version): the name of the batch's Parquet part."""
        d: dict[str, Any] = {
            "scenario": self.scenario,
            "cells": [[c.params, list(c.seeds), c.keep_traces] for c in self.cells],
            "duration": self.duration,
            "backend": self.backend,
            "macroswarm": __version__,
        }
        if self.capacity is not None:
            d["capacity"] = self.capacity
        return digest(d)

    def alone(self) -> list[BatchSpec]:
        """One batch per cell (to isolate a cell that raises)."""
        return [
            BatchSpec(self.scenario, (c,), self.duration, self.backend, self.capacity, self.group)
            for c in self.cells
        ]  # (a batch of one cell: its program is not known here)

    def only(self, keys: Sequence[str], traces: Sequence[str] = ()) -> BatchSpec:
        """The batch restricted to the cells ``keys``, traces kept for those in ``traces``
        (what one sweep of a shared batch owns: its results' hash names that sweep's part)."""
        cells = tuple(
            CellRun(c.key, c.params, c.seeds, c.key in traces) for c in self.cells if c.key in keys
        )
        return BatchSpec(
            self.scenario, cells, self.duration, self.backend, self.capacity, self.group,
            self.program, self.models,
        )  # fmt: skip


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
            "adaptive_range": sim.adaptive_range,
            "backend": backend,
        }
    )
    return key, fingerprint(events) if events else ""


def probe(exp: Experiment, cell: Cell) -> tuple[str, str]:
    """The structural key of ``cell``: build it on numpy with one replica, run one tick with
    its parameters tracked (to learn which ones the program and the metrics read)."""
    key, events, _ = _probe(exp, cell)
    return key, events


def _merged_switches(cells: Sequence[tuple[bool, bool, int, bool]]) -> tuple:
    """What a compiled program depends on of the merge of cells with these
    :attr:`Simulation.switches <macroswarm.sim.Simulation.switches>`: each model on if any
    cell turns it on; the longest retention only with loss (it sizes the ring)."""
    loss = any(c[1] for c in cells)
    return (
        any(c[0] for c in cells),
        loss,
        max(c[2] for c in cells) if loss else 0,
        any(c[3] for c in cells),
    )


_MODEL_COST = {"noise": 1, "loss": 2}
"""Relative run-time cost of a model compiled in at zero (measured on one core, B = 64:
noise +5 % on the rescue mission; loss +9 % on the V and the rescue): the cheaper one is
preferred when a batch could join either of two programs."""


def _promote(
    switches: list[tuple], sizes: list[int], raw_ticks: list[int]
) -> tuple[list[tuple], list[tuple[str, ...]]]:
    """JAX: run a batch with the compiled program of bigger batches of its group and size.

    A batch whose switches (noise, loss, ring ticks, failures) are a subset of those of another
    batch of the same group and size can run that batch's program with the missing models at
    zero (:attr:`~macroswarm.sim.Simulation.always_on`: the same numbers, on JAX up to the
    rounding of another compiled program), which saves compiling its own (7-35 s on one core)
    for a few per cent of its run. All batches of a program move together, to the program with
    the most batches (ties: the cheaper models added); failures are never added (they change
    the events); a lossy program is joined only where the batch's own retention gives its ring
    length.

    Returns:
        The switches each batch compiles and the models it turns on at zero.
    """
    sw = list(switches)
    extra: list[tuple[str, ...]] = [()] * len(sw)
    while True:
        count: dict[tuple, int] = {}
        for s, n in zip(sw, sizes, strict=True):
            count[(s, n)] = count.get((s, n), 0) + 1
        best: tuple | None = None
        for (s, n), c in count.items():
            for (t, m), d in count.items():
                if m != n or t == s or t[3] != s[3] or (s[0] and not t[0]) or (s[1] and not t[1]):
                    continue
                add = tuple(
                    k
                    for k, on, to in (("noise", s[0], t[0]), ("loss", s[1], t[1]))
                    if to and not on
                )
                if t[1] and any(  # the ring the batch's own retention gives must be t's
                    r != t[2]
                    for r, x, y in zip(raw_ticks, sw, sizes, strict=True)
                    if (x, y) == (s, n)
                ):
                    continue
                rank = (-d, sum(_MODEL_COST[a] for a in add), c)
                if best is None or rank < best[0]:
                    best = (rank, s, n, t, add)
        if best is None:
            return sw, extra
        _, s, n, t, add = best
        for i in range(len(sw)):
            if (sw[i], sizes[i]) == (s, n):
                sw[i] = t
                extra[i] = tuple(sorted(set(extra[i]) | set(add)))


def _probe(exp: Experiment, cell: Cell) -> tuple[str, str, tuple[bool, bool, int, bool]]:
    seeds = exp.seeds_of(cell)[:1]
    sim, run_kwargs, p = build_cell(exp.scenario, cell.params, seeds, "numpy", exp.duration)
    p.tracking = True
    try:
        kw = {**run_kwargs, "record_every": sim.dt}
        sim.run(duration=sim.dt, **kw)
    finally:
        p.tracking = False
    return (*structure_key(sim, run_kwargs, exp.backend), sim.switches)


def plan(
    exp: Experiment,
    cells: Sequence[Cell] | None = None,
    *,
    max_replicas: int = MAX_REPLICAS,
    share: bool = True,
    capacity: int | str | None = None,
) -> tuple[list[BatchSpec], dict[str, str]]:
    """Group the cells into batches.

    Args:
        exp: the experiment.
        cells: the cells to plan (default: all of them).
        max_replicas: replicas per batch at most (a group of cells beyond it is split between
            cells; one cell is never split).
        share: False: one batch per cell (the cell-by-cell baseline).
        capacity: the batches' :attr:`BatchSpec.capacity`.
    Returns:
        (batches, errors): the batches in grid order of their first cell, and the cells whose
        build failed (cell key → message).
    """
    cells = exp.cells() if cells is None else list(cells)
    planned, errors = plan_jobs([(exp, cells, capacity)], max_replicas=max_replicas, share=share)
    return [b for b, _ in planned], errors[0]


def plan_jobs(
    jobs: Sequence[tuple[Experiment, Sequence[Cell], int | str | None]],
    *,
    max_replicas: int = MAX_REPLICAS,
    share: bool = True,
) -> tuple[list[tuple[BatchSpec, dict[str, list[int]]]], list[dict[str, str]]]:
    """Group the cells of several experiments into batches; cells of different experiments
    with the same structure (and scenario, duration, backend and capacity) share a batch.

    Args:
        jobs: ``(experiment, cells to plan, capacity)`` per sweep.
        max_replicas, share: as :func:`plan`.
    Returns:
        ``(planned, errors)``: ``planned`` is ``(batch, owners)`` per batch, in order of first
        appearance, ``owners`` mapping each of its cell keys to the jobs (indices) that asked
        for it (the same cell with the same seeds in two sweeps runs once); ``errors`` holds
        per job the cells whose build failed (cell key → message).
    """
    errors: list[dict[str, str]] = [{} for _ in jobs]
    keyed: dict[tuple, list[tuple[str, CellRun, int]]] = {}
    flags: dict[tuple[str, str], tuple] = {}  # (scenario, cell key) -> switches
    for j, (exp, cells, cap) in enumerate(jobs):
        for cell in cells:
            try:
                if share:
                    key, events, flags[exp.scenario, cell.key] = _probe(exp, cell)
                else:
                    key, events = f"{j}:{cell.key}", ""
            except Exception as e:  # a cell that cannot be built is reported; the others go on
                errors[j][cell.key] = f"{type(e).__name__}: {e}"
                continue
            run = CellRun(cell.key, cell.params, tuple(exp.seeds_of(cell)), exp.keeps_traces(cell))
            where = (exp.scenario, exp.duration, exp.backend, cap, key)
            keyed.setdefault(where, []).append((events, run, j))
    groups: dict[tuple, list[CellRun]] = {}
    where_in: dict[tuple, dict[str, int]] = {}  # group -> cell key -> its place in the group
    owners: dict[tuple, dict[str, list[int]]] = {}
    for where, members in keyed.items():
        sigs = [e for e, _, _ in members if e]
        for events, run, j in members:  # cells without failure events join the first with some
            g: tuple = (where, events or (sigs[0] if sigs else ""))
            while True:  # a cell key appears once per batch: the same run shares, another splits
                at = where_in.get(g, {}).get(run.key)
                old = None if at is None else groups[g][at]
                if old is None or (old.params, old.seeds) == (run.params, run.seeds):
                    break
                g = (*g, "again")
            if at is None:
                where_in.setdefault(g, {})[run.key] = len(groups.setdefault(g, []))
                groups[g].append(run)
            elif run.keep_traces and not old.keep_traces:
                groups[g][at] = run
            owners.setdefault(g, {}).setdefault(run.key, []).append(j)
    planned = []
    for g, members in groups.items():
        (scenario, duration, backend, cap, _), _events = g[0], g[1]
        group = hashlib.sha256(repr(g).encode()).hexdigest()[:16]
        parts: list[list[CellRun]] = [[]]
        size = 0  # the replicas of parts[-1]
        for c in members:
            if parts[-1] and size + len(c.seeds) > max_replicas:
                parts.append([])
                size = 0
            parts[-1].append(c)
            size += len(c.seeds)
        switches = [
            _merged_switches([flags[scenario, x.key] for x in part]) if share else None
            for part in parts
        ]
        sizes = [sum(len(x.seeds) for x in part) for part in parts]
        models: list[tuple[str, ...]] = [()] * len(parts)
        if share and backend == "jax":
            raw = [max(flags[scenario, x.key][2] for x in part) for part in parts]
            switches, models = _promote(switches, sizes, raw)
        for part, sw, size, extra in zip(parts, switches, sizes, models, strict=True):
            program = ""
            if share:
                program = hashlib.sha256(repr((group, size, sw)).encode()).hexdigest()[:16]
            spec = BatchSpec(scenario, tuple(part), duration, backend, cap, group, program, extra)
            planned.append((spec, {x.key: owners[g][x.key] for x in part}))
    return planned, errors


def _cat(values: list[np.ndarray]) -> np.ndarray:
    return np.concatenate([np.asarray(v) for v in values])


def merge(sims: Sequence[Any]) -> Any:
    """One Simulation whose replicas are those of ``sims`` in order (same structure)."""
    from ...sim import Failures, Simulation

    if len(sims) == 1:
        return sims[0]
    s0 = sims[0]
    failures = []
    ref = max(sims, key=lambda s: len(s.failures))
    events = [s.failure_events for s in sims]
    for e, f0 in enumerate(ref.failures):
        fr, at, back = [], [], []
        for s, ev in zip(sims, events, strict=True):
            if s.failures:  # same events as ref (the structural key says so)
                fr.append(np.broadcast_to(np.asarray(s.failures[e].fraction, float), (s.replicas,)))
                at.append(ev[e]["at"])
                back.append(ev[e]["back"])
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
        adaptive_range=s0.adaptive_range,
    )


_SHARED: OrderedDict[tuple[str, str, int], Any] = OrderedDict()
_SHARED_LOCK = threading.Lock()
SHARED_GROUPS = 8
"""Planned groups whose first Simulation (program, metrics and compiled chunks) this process
keeps for the group's later batches (least recently used dropped first)."""
SHARED_PROGRAMS = 16
"""Compiled chunks a shared group keeps (a Simulation alone keeps 4): one per combination of
the simulator's switches (noise, loss, failures: up to 5 per formation family) and chunk
length, which a group's batches come back to in any order."""


def _share_compiled(
    spec: BatchSpec, sim: Any, run_kwargs: dict[str, Any]
) -> tuple[Any, dict[str, Any]]:
    """On JAX, run ``sim`` with the compiled programs of the first batch of its group and size.

    The batches of one planned group hold cells of one structure (the fingerprint of
    :func:`probe`: the same program and metrics code and captured values, the same platform
    settings), exactly what :func:`merge` relies on when it runs every cell of a batch with the
    first cell's program; only their per-replica data differ, and that is an argument of the
    compiled chunk. Reusing the first batch's program object lets its jitted chunks serve the
    later batches without tracing and lowering them again (seconds per batch; ~8 s for the
    rescue mission). Returns the simulation and the run options to use (the first batch's
    metric functions).
    """
    if spec.backend != "jax" or not spec.group:
        return sim, run_kwargs
    key = (spec.scenario, spec.group, spec.replicas)
    with _SHARED_LOCK:
        got = _SHARED.get(key)
        if got is None:
            sim.runner.keep_at_least(SHARED_PROGRAMS)
            _SHARED[key] = (sim, run_kwargs)
            while len(_SHARED) > SHARED_GROUPS:
                _SHARED.popitem(last=False)
            return sim, run_kwargs
        _SHARED.move_to_end(key)
    first, first_kwargs = got
    sim = sim.sharing(first)
    if "metrics" in first_kwargs:
        run_kwargs = {**run_kwargs, "metrics": first_kwargs["metrics"]}
    return sim, run_kwargs


_COMPILE_EVENTS = (
    "/jax/core/compile/jaxpr_trace_duration",
    "/jax/core/compile/jaxpr_to_mlir_module_duration",
    "/jax/core/compile/backend_compile_duration",
)
_compile_s: dict[int, float] = {}  # thread → seconds of JAX compilation (tracing included)
_listening: list[bool] = []


def _on_compile_event(event: str, duration: float, **_: Any) -> None:
    if event in _COMPILE_EVENTS:
        me = threading.get_ident()
        _compile_s[me] = _compile_s.get(me, 0.0) + duration


def run_batch(spec: BatchSpec) -> dict[str, Any]:
    """Build the batch's cells, merge them, run, and split the results by cell.

    Returns:
        ``{"hash", "times" (T,), "cells": {key: {"metrics": {name: (T, S)}, "positions":
        (T, S, N, 3) | None, "alive": (T, S, N) | None}}, "wall_s", "compile_s",
        "replicas"}``; ``compile_s``: seconds this batch's thread spent tracing, lowering and
        compiling JAX programs (0 on numpy).
    """
    t0 = time.perf_counter()
    me = threading.get_ident()
    if spec.backend == "jax":
        from ...core import backend as _backend
        from ...engine.jax_cache import use_fast_compile, use_jax_cache

        use_fast_compile()  # (a Dask worker's first batch: before its JAX backend starts)
        _backend.get("jax")
        use_jax_cache()
        with _SHARED_LOCK:
            if not _listening:
                from jax import monitoring

                monitoring.register_event_duration_secs_listener(_on_compile_event)
                _listening.append(True)
    _compile_s[me] = 0.0
    built = [
        build_cell(spec.scenario, c.params, c.seeds, spec.backend, spec.duration)
        for c in spec.cells
    ]
    sim = merge([b[0] for b in built])
    changes: dict[str, Any] = {"always_on": tuple(spec.models)}
    if threading.current_thread() is not threading.main_thread():
        # a runner's thread (LocalRunner's threads, a Dask worker's): the runner already runs
        # batches side by side, so the replicas stay one batch (macroswarm.sim.world.groups)
        changes["threads"] = 1
    if spec.capacity is not None and spec.backend == "jax" and sim.capacity is None:
        changes["capacity"] = sim.n if spec.capacity == "all" else int(spec.capacity)
    sim, run_kwargs = _share_compiled(spec, sim.replace(**changes), built[0][1])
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
        "compile_s": _compile_s.pop(me, 0.0),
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
    "plan_jobs",
    "run_batch",
    "shareable_params",
]
