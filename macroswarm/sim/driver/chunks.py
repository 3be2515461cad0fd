"""Advancing a run by a chunk of samples: a Python loop on numpy, one jitted scan on JAX.

A chunk is ``size`` samples of ``spec.every`` ticks each. On JAX the chunk is one
``lax.scan`` compiled once per (plan, size, record, metrics, every, ring length) and cached
(:class:`~macroswarm.engine.JitCache`); an overflow of the fixed neighbour capacity is
detected inside the scan and the chunk is redone with larger capacities (never truncated).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import fields
from dataclasses import replace as _replace
from typing import Any

import numpy as np

from ...engine import inbox
from ...engine.jit import JitCache
from ..world.search import SearchPlan, pad_slots, verlet
from . import tick
from .state import SimState, World, evolve


def run_numpy(spec: tick.Spec, w: World, s: SimState, size: int) -> tuple[SimState, dict]:
    """``size`` samples on numpy: ``(state', part)`` with the samples stacked ``(S, ...)``."""
    samples = []
    for _ in range(size):
        rec: dict = {}
        for _ in range(spec.every):
            s, rec = tick.step(spec, np, w, s)
        samples.append(tick.sample(spec, np, w, s, rec))
    return s, _stack(samples)


def static_key(spec: tick.Spec) -> tuple:
    """Everything of ``spec`` a compiled program depends on, hashable: every field of
    :class:`~.tick.Spec` (derived from its fields, so a new one cannot be left out), the metric
    functions and the environment by identity. A cache shared by simulations of one structure
    (:meth:`Simulation.share_compiled`) must not mix their flags: a noise-free and a noisy batch
    of one group differ only in ``noise``."""
    out = []
    for f in fields(spec):
        v = getattr(spec, f.name)
        if f.name == "metrics":
            v = tuple(v.items())
        elif f.name == "environment":
            v = id(v)
        out.append(v)
    return tuple(out)


def run_jax(
    spec: tick.Spec,
    w: World,
    s: SimState,
    size: int,
    cache: JitCache,
    n: int,
    reallocs: list[dict],
    on_event: Callable[[str], None] | None = None,
) -> tuple[SimState, dict, tick.Spec]:
    """``size`` samples as one jitted scan, redone with larger capacities on overflow.

    Returns ``(state', part, spec')``: ``spec'`` holds the plan the chunk ran with.
    """
    import jax

    while True:
        key = ("chunk", size, *static_key(spec))

        def compiling(spec: tick.Spec = spec) -> None:
            if on_event is not None:
                on_event(
                    f"compiling the run for JAX ({size} samples of {spec.every} ticks per chunk, "
                    f"neighbour capacity {spec.plan.capacity})"
                )

        fn = cache.get(key, lambda spec=spec: _chunk(spec, size), compiling)
        new, part = fn(w, evolve(s, overflow=s.links.overflow & False))
        if not bool(np.any(np.asarray(new.links.overflow))):
            return new, jax.tree_util.tree_map(np.asarray, part), spec
        needed = int(np.asarray(new.links.maxdeg)) + 1
        seen = None
        if spec.plan.method in ("cells", "verlet"):  # size the candidates and slots for the end
            ranges = np.asarray(new.links.ranges) if spec.plan.adapt else None
            seen = (
                np.asarray(new.motion.pos),
                np.asarray(new.links.alive),
                np.asarray(w.radius),
                ranges,
            )
        plan = spec.plan.grown(n, needed, seen)
        reallocs.append(
            {"at_tick": int(np.asarray(s.tick)), "from": spec.plan.config(), "to": plan.config()}
        )
        if plan == spec.plan:
            raise RuntimeError(
                f"neighbour search overflow that larger capacities cannot fix ({plan}); "
                "please report this"
            )
        if on_event is not None:
            what = f"neighbour capacity {spec.plan.capacity} → {plan.capacity}"
            if plan.candidates != spec.plan.candidates:
                old, to = (
                    "/".join(map(str, spec.plan.candidates)),
                    "/".join(map(str, plan.candidates)),
                )
                what += f", candidates per device {old} → {to}"
            on_event(f"{what}, recompiling")
        s = pad_state(s, plan.capacity)
        spec = _replace(spec, plan=plan)


def _chunk(spec: tick.Spec, size: int) -> Callable[[World, SimState], Any]:
    import jax
    import jax.numpy as jnp

    def chunk(w: World, s: SimState) -> Any:
        def one_tick(c: SimState) -> Any:
            return tick.step(spec, jnp, w, c)

        rec_shape = jax.eval_shape(lambda c: one_tick(c)[1], s)
        rec0 = jax.tree_util.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), rec_shape)

        def sample_body(c: SimState, _: Any) -> Any:
            if spec.every == 1:
                c2, rec = one_tick(c)
            else:

                def tick_body(cr: Any, _: Any) -> Any:
                    c3, r3 = one_tick(cr[0])
                    return (c3, r3), None

                (c2, rec), _ = jax.lax.scan(tick_body, (c, rec0), None, length=spec.every)
            return c2, tick.sample(spec, jnp, w, c2, rec)

        given = s.links.flat.dtype  # given back as it came (one input signature for every chunk)
        s = evolve(s, flat=s.links.flat.astype(_flat_dtype(spec, s)))  # reading()'s, on JAX
        if spec.plan.method == "dense" and s.links.idx.shape[2] == spec.plan.capacity:
            # the bitmasks the slots came from, carried from tick to tick (tick._dense_links)
            s = evolve(s, words=inbox.slot_words(jnp, s.links.idx, s.links.valid))
        if spec.plan.method == "verlet" and s.links.idx.shape[2] == spec.plan.capacity:
            # the list the ticks read, kept from tick to tick (tick.links; built here once)
            kept, over = verlet.fresh_list(s.motion.pos, w.radius, s.links.alive, spec.plan)
            s = evolve(s, kept=kept, overflow=s.links.overflow | over)
        if spec.shard is not None:  # (the carry stays where the run placed it)
            s = spec.shard.constrain(s)
        new, part = jax.lax.scan(sample_body, s, None, length=size)
        new = strong(evolve(new, words=None, kept=None, flat=new.links.flat.astype(given)))
        return (new if spec.shard is None else spec.shard.constrain(new)), part

    return chunk


def _flat_dtype(spec: tick.Spec, s: SimState) -> Any:
    """The dtype the ticks give ``flat`` (:func:`.inbox.reading`), for the state a scan starts
    from (the first state's, from numpy, is int64)."""
    import jax.numpy as jnp

    b, n = s.links.idx.shape[:2]
    return inbox.ring_index_dtype(jnp, spec.h * b * n)


def strong(tree: Any) -> Any:
    """``tree`` with every leaf strongly typed (same dtypes, same values).

    The state a run starts from is numpy arrays (strongly typed); a tick may give a leaf back
    weakly typed (``last = where(fire, tick * dt, last)``: a Python float times an int64 array
    is a weak float64). Handed to the next chunk, that leaf is another input type, so JAX
    traced and compiled the chunk a second time in every run. Casting the chunk's final state
    keeps one input signature.
    """
    import jax

    def cast(a: Any) -> Any:
        if getattr(getattr(a, "aval", None), "weak_type", False):
            return jax.lax.convert_element_type(a, a.dtype)
        return a

    return jax.tree_util.tree_map(cast, tree)


def step_jax(spec: tick.Spec, cache: JitCache) -> Callable[[World, SimState], SimState]:
    """One tick, jitted (for a user-owned loop of :meth:`Simulation.step`)."""
    import jax.numpy as jnp

    def one(w: World, s: SimState) -> SimState:
        new = tick.step(spec, jnp, w, evolve(s, flat=s.links.flat.astype(_flat_dtype(spec, s))))[0]
        return strong(evolve(new, flat=new.links.flat.astype(s.links.flat.dtype)))

    return cache.get(("step", *static_key(spec)), lambda: one)


def widest(plans: list[SearchPlan]) -> SearchPlan:
    """One plan that serves every one of ``plans`` (those of one run's replica groups, which
    grew apart): the largest capacity and, for the cells search, the largest candidates."""
    out = max(plans, key=lambda p: p.capacity)
    if any(p != out for p in plans) and out.candidates:
        cands = [p.candidates for p in plans if len(p.candidates) == len(out.candidates)]
        out = _replace(out, candidates=tuple(int(max(c)) for c in zip(*cands, strict=True)))
    if any(p.listed > out.listed for p in plans):  # ("verlet": the longest list)
        out = _replace(out, listed=max(p.listed for p in plans))
    return out


def pad_state(s: SimState, k: int) -> SimState:
    """``s`` with its neighbour slots padded to ``k`` (after a capacity growth)."""
    import jax.numpy as jnp

    kk = s.links.idx.shape[2]
    if kk >= k:
        return s
    idx, valid = pad_slots(jnp, s.links.idx, s.links.valid, k)
    b, n = s.links.edge.shape[:2]

    def pad(a: Any, value: Any) -> Any:
        return jnp.concatenate([a, jnp.full((b, n, k - kk), value, a.dtype)], axis=2)

    return evolve(
        s,
        idx=idx,
        valid=valid,
        edge=pad(s.links.edge, inbox.NEVER),
        # what reading() gives a slot that is not fresh: the device's own row (never read)
        flat=jnp.concatenate(
            [s.links.flat, inbox.ring_rows(jnp, idx[:, :, kk - 1 :], s.links.flat.dtype)], 2
        ),
        fresh=pad(s.links.fresh, False),
    )


def _stack(samples: list[dict]) -> dict[str, Any]:
    return {
        "positions": np.stack([s["positions"] for s in samples]),
        "alive": np.stack([s["alive"] for s in samples]),
        "outputs": {k: np.stack([s["outputs"][k] for s in samples]) for k in samples[0]["outputs"]},
        "metrics": {
            k: np.stack([np.asarray(s["metrics"][k]) for s in samples])
            for k in samples[0]["metrics"]
        },
    }


__all__ = ["SearchPlan", "pad_state", "run_jax", "run_numpy", "step_jax", "widest"]
