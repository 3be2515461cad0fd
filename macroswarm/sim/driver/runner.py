"""The driver of :meth:`Simulation.run <macroswarm.sim.Simulation.run>`: the caches its runs
share, and a run as a short sequence of named steps.

A :class:`Runner` owns what a simulation learns across runs — the compiled chunks
(:class:`~macroswarm.engine.jit.JitCache`), the host-side preparations remembered per setting
(the program's structure, the settled ranges, the first neighbour plan) and the neighbour plan
a run grew to — so that the :class:`~macroswarm.sim.Simulation` itself stays a frozen
configuration. Simulations of one structure (the same program object, platform settings and
shapes; only per-replica data differing) may share a runner: the later ones run the first's
compiled programs without tracing again (what a sweep's batches of one group do).

A run (:func:`run`): :func:`request` checks what is asked (duration, sampling, metrics, chunk
size, output folder) → :func:`prepare` builds the inputs, the structure, the tick's static
configuration and the first states, one per replica group → :func:`advance` runs the chunks
into a :class:`~macroswarm.sim.recording.recorder.Recorder` → :func:`finish` writes the
resolved configuration, the outcome and the result.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from dataclasses import replace as dc_replace
from pathlib import Path
from typing import Any

import numpy as np

from ...engine.checks import finite_float, positive_int, ticks_of
from ...engine.jax_cache import use_jax_cache
from ...engine.jit import JitCache
from ...engine.pytree import ensure_registered
from ...files import jsonable
from ..recording.recorder import Recorder, chunk_plan, sample_bytes
from ..recording.result import SimulationResult, prepare_folder, write_side_files
from ..world import groups, search
from . import chunks, tick
from .diagnostics import warn_nonfinite, warn_resolution
from .initial import Structure, initial_state, record_names
from .state import SimState, World

Simulation = Any
"""(a :class:`~macroswarm.sim.Simulation`: this module is what it runs with, so it does not
import it)"""

Event = Callable[[str], None]


class Runner:
    """The caches the runs of one simulation (or of simulations of one structure) share.

    Args:
        programs: compiled chunks kept (least recently used dropped first).
        compiled: another runner's compiled chunks to use (and add to) instead of its own.

    Attributes:
        compiled: the compiled chunks and steps (JAX), keyed by everything static.
        learned: ``(first plan, grown plan)``: the neighbour plan a run grew the first plan of
            these settings to, where the next run starts (no second overflow), or None.
    """

    def __init__(self, programs: int = 4, compiled: JitCache | None = None) -> None:
        self.compiled = JitCache(programs) if compiled is None else compiled
        self.learned: tuple[search.SearchPlan, search.SearchPlan] | None = None
        self._memo: dict[str, tuple[Any, np.ndarray, Any]] = {}

    def with_compiled(self) -> Runner:
        """A runner of its own (remembered preparations, learned plan) that shares this one's
        compiled chunks."""
        return Runner(compiled=self.compiled)

    def keep_at_least(self, programs: int) -> None:
        """Keep at least ``programs`` compiled chunks (a runner a group's batches share)."""
        self.compiled.size = max(self.compiled.size, positive_int(programs, "programs"))

    def remembered(
        self, name: str, key: Any, positions: np.ndarray, make: Callable[[], Any]
    ) -> Any:
        """``make()``, kept for the next run while ``key`` (the settings it came from) and the
        initial ``positions`` (the same array object) stay the same."""
        known = self._memo.get(name)
        if known is None or known[0] != key or known[1] is not positions:
            known = self._memo[name] = (key, positions, make())
        return known[2]


@dataclass(frozen=True)
class Request:
    """What a run is asked to do, checked (see :meth:`Simulation.run`).

    Attributes:
        duration: s. ticks: ``duration / dt``. every: ticks between samples.
        samples: how many samples. record: the names to sample. metrics: name → function.
        chunk: samples per chunk, or None (planned). folder: the output folder, or None.
    """

    duration: float
    ticks: int
    every: int
    samples: int
    record: tuple[str, ...]
    metrics: dict[str, Callable[[Any, Any], Any]]
    chunk: int | None
    folder: Path | None


def request(
    sim: Simulation,
    duration: float,
    record_every: float | None,
    record: Sequence[str],
    metrics: dict[str, Callable[[Any, Any], Any]] | None,
    out: str | Path | None,
    chunk: int | None,
) -> Request:
    """The run's request, checked against the simulation (raises ValueError saying what is
    wrong and what would be right); creates the output folder last."""
    duration = finite_float(duration, "duration", low=0.0, strict=True)
    ticks = ticks_of(duration, sim.dt, "duration")
    every_s = (
        sim.dt
        if record_every is None
        else finite_float(record_every, "record_every", low=0.0, strict=True)
    )
    every = ticks_of(every_s, sim.dt, "record_every")
    if every < 1 or ticks % every:
        raise ValueError(
            f"record_every = {every_s:g} s must be a multiple of dt = {sim.dt:g} s that "
            f"divides the duration {duration:g} s"
        )
    mask = sim._schedule.mask
    if mask is not None and mask.shape[0] < ticks:
        raise ValueError(
            f"the explicit schedule has {mask.shape[0]} ticks; this run needs "
            f"{ticks} (duration / dt)"
        )
    metrics = dict(metrics or {})
    for name, fn in metrics.items():
        if not callable(fn):
            raise ValueError(f"metric {name!r} must be a function (frame, xp) -> (B,) values")
    if chunk is not None:
        chunk = positive_int(chunk, "chunk")
    folder = None if out is None else prepare_folder(out)
    return Request(duration, ticks, every, ticks // every, tuple(record), metrics, chunk, folder)


@dataclass
class Prepared:
    """A run ready to start: its inputs and first states, one per replica group.

    Attributes:
        world: the whole run's inputs. spans: ``(lo, hi)`` replicas of each group.
        worlds, states: each group's inputs and state. spec: the tick's static configuration.
        shapes: recorded name → (per-device shape, dtype). plan: the first neighbour plan.
    """

    world: World
    spans: list[tuple[int, int]]
    worlds: list[World]
    states: list[SimState]
    spec: tick.Spec
    shapes: dict[str, tuple[tuple[int, ...], Any]]
    plan: search.SearchPlan


def group_bounds(sim: Simulation) -> list[tuple[int, int]]:
    """The replicas of each group a run runs at once (JAX; one group on numpy and with an
    environment, whose arrays are the environment's own, and sharded over JAX devices)."""
    if sim.xp is np or sim.environment is not None or sim._layout is not None:
        return [(0, sim.replicas)]
    return groups.bounds(sim.replicas, groups.group_count(sim.replicas, sim.threads))


def prepare(sim: Simulation, req: Request) -> Prepared:
    """The inputs, the program's structure, the tick's configuration and the first states."""
    world = sim.world(req.duration)
    plan = sim._first_plan()
    spans = group_bounds(sim)
    bg = spans[0][1] - spans[0][0]
    worlds = [world] if len(spans) == 1 else [groups.world_slice(world, *p) for p in spans]
    disc: Structure = sim._discover(worlds[0], plan.capacity, 0, bg)  # (every group's)
    names, sens, shapes = record_names(req.record, disc, bg, sim.n)
    spec = sim._spec(
        h=sim._ring_length(),
        duration=req.duration,
        record=names,
        sensors_recorded=sens,
        metrics=req.metrics,
        every=req.every,
        plan=plan,
    )
    spec = dc_replace(spec, b=bg)
    ranges = sim._settled_ranges()
    states = [
        initial_state(
            spec, w_g, disc, sim.initial_positions[lo:hi], None if ranges is None else ranges[lo:hi]
        )
        for w_g, (lo, hi) in zip(worlds, spans, strict=True)
    ]
    if sim.xp is not np:
        import jax

        use_jax_cache()  # compiled chunks persist across processes (MACROSWARM_JAX_CACHE=off)
        ensure_registered()
        if sim._layout is None:
            worlds, states = jax.device_put((worlds, states))
        else:  # each leaf split over the devices (engine.sharding)
            worlds, states = sim._layout.place((worlds, states))
    return Prepared(world, spans, worlds, states, spec, shapes, plan)


def _chunk_groups(
    sim: Simulation,
    p: Prepared,
    size: int,
    reallocs: list[dict],
    on_event: Event | None,
    pool: Any,
) -> dict:
    """One chunk of every group (on ``pool``'s threads once its program is compiled), the
    groups' samples joined; a capacity one group grew to is given to all (one program).
    Updates ``p.states`` and ``p.spec``; returns the chunk's samples."""
    cache = sim.runner.compiled
    spec, spans = p.spec, p.spans

    def one(g: int) -> tuple[SimState, dict, tick.Spec, list[dict]]:
        grown: list[dict] = []
        s, part, sp = chunks.run_jax(
            spec, p.worlds[g], p.states[g], size, cache, sim.n, grown, on_event
        )
        if len(spans) > 1:
            for r in grown:
                r["replicas"] = list(spans[g])
        return s, part, sp, grown

    if len(spans) == 1:
        s, part, sp, grown = one(0)
        reallocs.extend(grown)
        p.states, p.spec = [s], sp
        return part
    first = [] if ("chunk", size, *chunks.static_key(spec)) in cache else [one(0)]
    rest = list(pool.map(one, range(len(first), len(spans))))
    done = first + rest
    for d in done:
        reallocs.extend(d[3])
    plan = chunks.widest([d[2].plan for d in done])
    p.spec = dc_replace(spec, plan=plan)
    p.states = [chunks.pad_state(d[0], plan.capacity) for d in done]
    return groups.join_parts([d[1] for d in done])


def advance(
    sim: Simulation,
    req: Request,
    p: Prepared,
    recorder: Recorder,
    progress: Callable[[float, float], None] | None,
    on_event: Event | None,
) -> list[dict]:
    """Run every chunk into ``recorder`` (closed at the end, aborted on any exception);
    returns the neighbour re-allocations it made."""
    per_sample = sample_bytes(
        sim.replicas, sim.n, sum(max(1, math.prod(s)) for s, _ in p.shapes.values())
    )
    size_of = chunk_plan(req.samples, per_sample, streamed=req.folder is not None, chunk=req.chunk)
    reallocs: list[dict] = []
    pool = None
    try:
        done = 0
        while done < req.samples:
            size = min(size_of, req.samples - done)
            if sim.xp is np:
                state, part = chunks.run_numpy(p.spec, p.worlds[0], p.states[0], size)
                p.states = [state]
            else:
                if len(p.spans) > 1 and pool is None:
                    import concurrent.futures as cf

                    pool = cf.ThreadPoolExecutor(len(p.spans), thread_name_prefix="replicas")
                part = _chunk_groups(sim, p, size, reallocs, on_event, pool)
                if p.spec.plan != p.plan:
                    sim.runner.learned = (sim._initial_plan(), p.spec.plan)
            part["times"] = (np.arange(done + 1, done + size + 1) * req.every) * sim.dt
            done += size
            recorder.add(part)
            if progress is not None:
                progress(done * req.every * sim.dt, req.duration)
        recorder.close()
    except BaseException:
        recorder.abort()
        raise
    finally:
        if pool is not None:
            pool.shutdown()
    return reallocs


def finish(
    sim: Simulation,
    req: Request,
    p: Prepared,
    recorder: Recorder,
    reallocs: list[dict],
    wall0: float,
) -> SimulationResult:
    """The result: the final state checked, the resolved configuration and the outcome,
    written next to the samples when the run streams to a folder."""
    final = groups.join_final(p.states if sim.xp is np else [_host(s) for s in p.states])
    warn_nonfinite(final, sim.dt)
    warn_resolution(final.motion.pos, sim.max_speed, sim.dt, "final")
    cfg = sim.config(req.duration)
    cfg["duration"] = req.duration
    cfg["ticks"] = req.ticks
    cfg["retention_ticks"] = int(np.max(p.world.max_age))
    cfg["recording"] = {
        "every": req.every * sim.dt,
        "every_ticks": req.every,
        "samples": req.samples,
        "outputs": {k: {"shape": list(s), "dtype": str(d)} for k, (s, d) in p.shapes.items()},
        "metrics": list(req.metrics),
    }
    outcome = jsonable(
        {
            "neighbours": {
                "capacity": int(final.links.idx.shape[2]),
                "method": "cells (numpy, exact)",
            }
            if sim.xp is np
            else p.spec.plan.config(),
            "stats": {
                "sent": final.counters.sent.tolist(),
                "delivered": final.counters.delivered.tolist(),
                "rounds": final.clock.rounds.sum(axis=1).tolist(),
                "nonfinite_velocities": final.counters.nonfinite.tolist(),
                "reallocations": reallocs,
                "wall_s": _time.perf_counter() - wall0,
            },
        }
    )
    result = SimulationResult(
        times=(np.arange(1, req.samples + 1) * req.every) * sim.dt,
        metrics=recorder.metrics(),
        config=cfg,
        initial_positions=sim.initial_positions.copy(),
        outcome=outcome,
        folder=req.folder,
        samples=recorder.in_memory(),
    )
    if req.folder is not None:
        write_side_files(req.folder, result)
    return result


def run(
    sim: Simulation,
    req: Request,
    progress: Callable[[float, float], None] | None = None,
    on_event: Event | None = None,
    on_chunk: Callable[[dict[str, Any]], None] | None = None,
) -> SimulationResult:
    """One run of ``sim`` as asked by ``req``: prepare, advance chunk by chunk, finish."""
    wall0 = _time.perf_counter()
    warn_resolution(sim.initial_positions, sim.max_speed, sim.dt, "initial")
    p = prepare(sim, req)
    kept = {k: s for k, (s, _) in p.shapes.items()}
    recorder = Recorder(req.folder, kept, sim.replicas, sim.n, list(req.metrics), on_chunk)
    reallocs = advance(sim, req, p, recorder, progress, on_event)
    return finish(sim, req, p, recorder, reallocs, wall0)


def _host(tree: Any) -> Any:
    import jax

    return jax.tree_util.tree_map(np.asarray, tree)


__all__ = ["Prepared", "Request", "Runner", "advance", "finish", "prepare", "request", "run"]
