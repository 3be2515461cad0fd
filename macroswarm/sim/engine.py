"""Running rounds over a fixed neighbour table, on numpy or as one ``lax.scan`` on JAX.

The runner state is ``(state, export, outputs, last_time)``. Each tick evaluates the program for
every device; only the devices that fire commit their new state, export and outputs (the
others keep theirs, as a device that does not run a round).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.backend import namespace_of, take_rows
from ..core.context import ContextError, RoundEnv
from ..core.random import stable_hash, uniform
from ..core.round import evaluate


class GatherInbox:
    """Neighbours' last exports, gathered through a neighbour table.

    Args:
        export: path → (value leaves ``(B, N, ...)``, domain mask ``(B, N)``) of every device.
        flat: ``(B, N, K-1)`` flat indices ``b * N + j`` of the neighbour in each slot.
    """

    def __init__(self, export: dict[str, Any], flat: Any) -> None:
        self.export = export
        self.flat = flat
        self.xp = namespace_of(flat)

    def read(self, path: str, leaves: list[Any]) -> tuple[list[Any], Any]:
        if path not in self.export:
            raise missing_export(path)
        vals, mask = self.export[path]
        b, n = mask.shape
        out = [take_rows(self.xp, v.reshape((b * n,) + v.shape[2:]), self.flat) for v in vals]
        return out, take_rows(self.xp, mask.reshape(b * n), self.flat)


def missing_export(path: str) -> ContextError:
    """The error for a read of a path no neighbour ever exported."""
    return ContextError(
        f"no export for {path}: the program's structure changed since the first round "
        "(a construct called only in some rounds?). Call every construct in every round; "
        "choose results with mux/branch instead of Python if."
    )


def check_structure(new: dict, old: dict) -> None:
    """Raise if a round produced other paths than the first one."""
    if new.keys() != old.keys():
        extra = sorted(set(new) ^ set(old))
        raise ContextError(
            f"the program's structure changed between rounds (paths {extra[:4]}). A program "
            "must call the same constructs in every round; use mux/branch to choose values."
        )


def tree_where(xp: Any, cond: Any, new: Any, old: Any) -> Any:
    """Leaf-wise ``where(cond, new, old)`` with ``cond`` ``(B, N)`` broadcast over values."""
    if isinstance(new, dict):
        check_structure(new, old)
        return {k: tree_where(xp, cond, new[k], old[k]) for k in new}
    if isinstance(new, tuple | list):
        return type(new)(tree_where(xp, cond, a, b) for a, b in zip(new, old, strict=True))
    c = cond.reshape(cond.shape + (1,) * (new.ndim - 2))
    return xp.where(c, new, old)


def tree_replace(xp: Any, new: Any, old: Any) -> Any:
    """``new`` in place of ``old``, leaf by leaf, with ``old``'s dtypes and shapes: what
    :func:`tree_where` gives when ``cond`` is true everywhere, without the selection."""
    if isinstance(new, dict):
        check_structure(new, old)
        return {k: tree_replace(xp, new[k], old[k]) for k in new}
    if isinstance(new, tuple | list):
        return type(new)(tree_replace(xp, a, b) for a, b in zip(new, old, strict=True))
    a = xp.asarray(new, dtype=old.dtype)
    return a if a.shape == old.shape else xp.broadcast_to(a, old.shape)


@dataclass(frozen=True)
class Schedule:
    """When devices fire. ``kind``: "sync" (all, every round), "random" (each device with
    probability ``p`` per round, counter-based), or "explicit" (a ``(R, B, N)`` firing mask,
    passed to the step as ``static["mask"]``)."""

    kind: str
    p: float = 0.5


def make_step(program: Any, xp: Any, schedule: Schedule, dt: float):
    """Build ``step(static, carry, step_index) -> (carry, outputs)``.

    ``static`` holds ``ids``, ``seed``, ``sensors``, ``nbr_vector``, ``nbr_valid``,
    ``nbr_distance``, ``flat`` (and ``mask`` for an explicit schedule); ``carry`` is
    ``(state, export, outputs, last_fire_time, round_counter)``; ``step_index`` counts the steps
    of this run (it indexes an explicit schedule).
    """

    def step(static: dict[str, Any], carry: Any, step_index: Any) -> Any:
        state, export, out_prev, last_t, i = carry
        t = i * dt
        time = xp.full(static["ids"].shape, 1.0) * t
        env = RoundEnv(
            xp=xp,
            ids=static["ids"],
            seed=static["seed"],
            tick=i,
            time=time,
            # synchronous rounds are exactly dt apart (time - last_t would add rounding error)
            dt=xp.full(time.shape, dt)
            if schedule.kind == "sync"
            else xp.where(last_t < 0, dt, time - last_t),
            sensors=static["sensors"],
            nbr_vector=static["nbr_vector"],
            nbr_valid=static["nbr_valid"],
            nbr_distance=static.get("nbr_distance"),
            inbox=GatherInbox(export, static["flat"]),
        )
        out, ex2, st2 = evaluate(program, env, state)
        if schedule.kind == "sync":
            check_structure(st2, state)
            check_structure(ex2, export)
            return (st2, ex2, out, time, i + 1), out
        if schedule.kind == "random":
            fire = (
                uniform(xp, static["seed"], i, stable_hash("schedule"), static["ids"]) < schedule.p
            )
        else:
            fire = static["mask"][step_index]
        state = tree_where(xp, fire, st2, state)
        export = tree_where(xp, fire, ex2, export)
        out = tree_where(xp, fire, out, out_prev)
        return (state, export, out, xp.where(fire, time, last_t), i + 1), out

    return step


_JIT_CACHE: dict[Any, Any] = {}


def run_loop(
    program: Any,
    xp: Any,
    schedule: Schedule,
    dt: float,
    static: dict[str, Any],
    carry: Any,
    rounds: int,
    history: bool,
) -> tuple[Any, Any]:
    """Run ``rounds`` steps: a Python loop on numpy, one jitted ``lax.scan`` on JAX.

    On JAX the compiled scan is cached per (program, schedule, dt, rounds, history), and JAX
    re-uses it for every network of the same shapes.
    """
    step = make_step(program, xp, schedule, dt)
    if xp is np:
        hist = []
        for i in range(rounds):
            carry, out = step(static, carry, np.int64(i))
            if history:
                hist.append(out)
        if history:
            from ..core.tree import tree_map

            stacked = (
                tree_map(lambda *xs: np.stack(xs), *hist)
                if hist
                else tree_map(lambda a: a[None][:0], carry[2])  # 0 rounds: (0, B, N, ...)
            )
            return carry, stacked
        return carry, None
    import jax

    key = (program, schedule.kind, schedule.p, dt, rounds, history)
    fn = _JIT_CACHE.get(key)
    if fn is None:

        def scan(st: Any, c: Any) -> Any:
            def body(c2: Any, i: Any) -> Any:
                c3, out = step(st, c2, i)
                return c3, (out if history else None)

            return jax.lax.scan(body, c, xp.arange(rounds, dtype=np.int64))

        fn = jax.jit(scan)
        if len(_JIT_CACHE) > 64:
            _JIT_CACHE.clear()
        _JIT_CACHE[key] = fn
    return fn(static, carry)
