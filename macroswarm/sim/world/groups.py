"""Replica groups: a JAX run's replicas split into equal groups that run at once, one thread each.

The replicas of a batch never interact: each depends only on its seed and parameters
(tests/sim/test_reproducibility.py). A run of ``B`` replicas on ``G`` groups runs ``G``
batches of ``B / G`` (at least :data:`MIN_GROUP`) with one compiled chunk, each on its own
thread (JAX releases the interpreter while XLA computes), and joins their samples in replica
order: the same positions, outputs and counts as one batch, bit for bit
(tests/sim/test_groups.py). A metric that sums over the devices can differ in its last bits:
XLA compiles each batch shape's reductions on their own (the 49-drone V's ``slot_error`` at
B = 80 in groups of 20: 1.4e-14 m apart; in groups of 40: equal). XLA's own
threads split each operation of one batch across the cores; independent batches keep the
cores busier (timings: bench/results/formations.md).

Only the state a chunk needs and the samples are per group; the configuration, recorder and
outcome stay the run's.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import fields
from typing import Any

import numpy as np

from ..driver.state import PART_OF, SimState, World, evolve


def usable_cores() -> int:
    """The cores this process may run on (its affinity), at least 1."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


MIN_GROUP = 2
"""Replicas per group, at least: XLA compiles a batch of one replica otherwise (its size-1 axis
is dropped), and the last bits of some results differ from the same replica's in a batch
(measured: positions 3e-13 apart after 40 ticks); from two on they have been bit-identical."""


def group_count(replicas: int, wanted: int | None) -> int:
    """Groups for ``replicas``: ``wanted`` (None: one per usable core), lowered to the largest
    count that divides the replicas evenly (equal groups share one compiled chunk) into groups
    of at least :data:`MIN_GROUP`."""
    g = usable_cores() if wanted is None else wanted
    g = max(1, min(g, replicas // MIN_GROUP))
    while replicas % g:
        g -= 1
    return g


def bounds(replicas: int, groups: int) -> list[tuple[int, int]]:
    """``[(lo, hi), ...]``: the replicas of each group, in order."""
    size = replicas // groups
    return [(i * size, (i + 1) * size) for i in range(groups)]


_WORLD_AXIS_1 = {"mask"}  # (ticks, B, N)


def world_slice(w: World, lo: int, hi: int) -> World:
    """The inputs of replicas ``lo:hi`` of a numpy :class:`World` (without an environment)."""
    if w.env:
        raise ValueError("replica groups need a run without an environment")
    out: dict[str, Any] = {}
    for f in fields(World):
        v = getattr(w, f.name)
        if v is None or f.name in ("axes", "env"):
            out[f.name] = v
        elif f.name == "consts":
            out[f.name] = {k: a[lo:hi] for k, a in v.items()}
        elif f.name == "fail":  # (E, B, ...)
            out[f.name] = {k: a[:, lo:hi] for k, a in v.items()}
        elif f.name in _WORLD_AXIS_1:
            out[f.name] = v[:, lo:hi]
        else:
            out[f.name] = v[lo:hi]
    return World(**out)


def join_parts(parts: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """One chunk's samples of every group (``(S, B_g, ...)``; metrics ``(S, B_g)``), joined
    along the replica axis in group order."""
    if len(parts) == 1:
        return parts[0]

    def cat(pick: Any) -> Any:
        return np.concatenate([np.asarray(pick(p)) for p in parts], axis=1)

    out = {k: cat(lambda p, k=k: p[k]) for k in ("positions", "alive")}
    for group in ("outputs", "metrics"):
        out[group] = {k: cat(lambda p, g=group, k=k: p[g][k]) for k in parts[0][group]}
    return out


_JOINED = ("pos", "alive", "rounds", "sent", "delivered", "nonfinite", "bad_tick", "bad", "idx")


def join_final(states: Sequence[SimState]) -> SimState:
    """The groups' final states (numpy) as one, for what a run reports after its last chunk:
    positions, liveness, rounds, message counts, non-finite goals and the slots' shape. The
    other fields are the first group's (they are not read after a run)."""
    if len(states) == 1:
        return states[0]
    joined = {
        k: np.concatenate([getattr(getattr(s, PART_OF[k]), k) for s in states], axis=0)
        for k in _JOINED
    }
    return evolve(states[0], **joined)


__all__ = [
    "MIN_GROUP",
    "bounds",
    "group_count",
    "join_final",
    "join_parts",
    "usable_cores",
    "world_slice",
]
