"""Verlet lists over the cell search (JAX): the slots of a moving swarm without a sort a tick.

A *list* holds, per device, every device within ``radius + skin`` at the positions it was
built at (``ref``), by ascending id: ``cand`` ``(B, N, C)`` and its length ``count``
``(B, N)``, from the cell search of :mod:`.cells_jax` at the widened range. While no device
has moved more than ``skin / 2`` from ``ref`` (and nobody died or came back), every pair
within ``radius`` now was within ``radius + skin`` then, so the list holds every neighbour:
a tick only tests the ``C`` listed distances (three gathers of coordinates, no sort, no
binary search) and keeps the ``K - 1`` lowest listed ids in range — the slot layout of
:mod:`.slots`, bit for bit what the cell search gives. The list is rebuilt (the cell search,
with its sorts) only when the test above fails: every ``skin / (2 v dt)`` ticks or so for
devices at speed ``v``.

The listed devices in range are a bitmask over list positions, ``words`` ``(B, N, W)``,
``W = ceil(C / 64)``; between rebuilds an edge's old slot is found from the previous tick's
bitmask by a popcount (:func:`carry_by_words`), not by comparing ids.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from .dense_jax import lowest_in_words, pack_bits
from .plan import MARGIN, SearchPlan


class KeptList(NamedTuple):
    """A list kept over ticks (inside a compiled chunk): what :func:`kept_slots` reads.

    Attributes:
        cand: ``(B, N, C)`` int32 the listed ids (:func:`build`). count: ``(B, N)`` int32.
        ref: ``(B, N, 3)`` the positions it was built at, m. ref_alive: ``(B, N)`` who was
            alive then.
        words: ``(B, N, W)`` uint64 the last tick's listed devices in range (:func:`slots`).
        aligned: ``()`` bool, ``words`` are the bits of the last tick's slots in this list
            (false for a list just built: the next tick matches its edges by id).
    """

    cand: Any
    count: Any
    ref: Any
    ref_alive: Any
    words: Any
    aligned: Any


def fresh_list(pos: Any, radius: Any, alive: Any, plan: SearchPlan) -> tuple[KeptList, Any]:
    """``(list, overflow (B,))``: a list built at ``pos`` (not yet aligned with any slots)."""
    import jax.numpy as jnp

    cand, count, over, _ = build(pos, radius, alive, plan)
    b, n, c = cand.shape
    words = jnp.zeros((b, n, -(-c // 64)), jnp.uint64)
    return KeptList(cand, count, pos, alive, words, jnp.asarray(False)), over


def kept_slots(
    kept: KeptList,
    pos: Any,
    radius: Any,
    alive: Any,
    plan: SearchPlan,
    old_idx: Any,
    old_valid: Any,
    old_edge: Any,
    never: int,
    ranges: Any = None,
) -> tuple[Any, ...]:
    """One tick of a kept list: rebuilt first where :func:`stale`, then the slots and the
    edges' arrival ticks carried over from the previous tick's slots.

    Returns ``(idx, valid, overflow (B,), degree, edge (B, N, K-1), list')``: the slots
    of :func:`slots` (the cell search's, bit for bit) and the largest degree ``()``, as
    :func:`search` gives them; ``edge`` by :func:`carry_by_words` from
    the previous bitmask where the list was kept, by
    :func:`~macroswarm.engine.inbox.carry_edges` where it was rebuilt or just built (its
    positions are not those of the last slots); ``overflow`` also where the rebuilt list
    overflowed.
    """
    import jax
    import jax.numpy as jnp

    from ....engine.inbox import carry_edges

    rebuild = stale(pos, kept.ref, alive, kept.ref_alive, plan.skin)
    b = pos.shape[0]

    # a loop of zero or one pass rather than a conditional (its carry is updated in place)
    def again(c: tuple) -> tuple:
        new, over = fresh_list(pos, radius, alive, plan)
        return (jnp.asarray(False), new, over)

    _, kept2, over = jax.lax.while_loop(
        lambda c: c[0], again, (rebuild, kept, jnp.zeros((b,), bool))
    )
    idx, valid, overflow, degree, words, at = _slots(
        kept2.cand, kept2.count, pos, radius, alive, plan.capacity, ranges
    )

    def by_words(_: Any) -> Any:
        return carry_by_words(kept.words, old_edge, at, valid, never)

    def by_ids(_: Any) -> Any:
        return carry_edges(jnp, old_idx, old_valid, old_edge, idx, valid, changed=True)

    edge = jax.lax.cond(rebuild | ~kept.aligned, by_ids, by_words, None)
    return (
        idx,
        valid,
        overflow | over,
        jnp.max(degree),
        edge,
        kept2._replace(words=words, aligned=jnp.asarray(True)),
    )


def build(pos: Any, radius: Any, alive: Any, plan: SearchPlan) -> tuple[Any, Any, Any, Any]:
    """A fresh list: ``(cand (B, N, C) int32, count (B, N) int32, overflow (B,), longest)``.

    ``C = plan.listed``; the cells (``plan.cell_size >= radius + plan.skin``) and their
    candidates are the plan's. ``cand`` holds the listed ids by ascending id, then the
    device itself (padding, never counted). ``overflow``: a device lists more than ``C``
    devices, or a group more candidates than it holds (the runner re-allocates).
    """
    from dataclasses import replace

    import jax.numpy as jnp

    from .cells_jax import search as cell_search

    wide = replace(plan, capacity=plan.listed + 1, adapt=0)
    idx, valid, overflow, longest = cell_search(pos, radius + plan.skin, alive, wide)
    cand = idx[:, :, 1:].astype(jnp.int32)
    count = valid[:, :, 1:].sum(axis=2, dtype=jnp.int32)
    return cand, count, overflow, longest


def stale(pos: Any, ref: Any, alive: Any, ref_alive: Any, skin: float) -> Any:
    """``()`` bool: whether a list built at ``ref`` (alive ``ref_alive``) may miss a
    neighbour at ``pos``: a device moved more than ``MARGIN · skin``, or the alive changed."""
    import jax.numpy as jnp

    d = pos - ref
    d2 = (d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) + d[..., 2] * d[..., 2]
    moved = jnp.where(jnp.isfinite(d2), d2, jnp.inf) > (MARGIN * skin) ** 2
    return jnp.any(moved) | jnp.any(alive != ref_alive)


def slots(
    cand: Any, count: Any, pos: Any, radius: Any, alive: Any, capacity: int, ranges: Any = None
) -> tuple[Any, Any, Any, Any, Any]:
    """The slot layout from a list: ``(idx (B,N,K) int64, valid, overflow (B,), degree
    (B, N) int64, words (B, N, W) uint64)``.

    Args:
        cand, count: the list (:func:`build`). pos: ``(B, N, 3)`` positions now, m.
        radius: ``(B,)`` m. alive: ``(B, N)``. capacity: ``K``, self included.
        ranges: ``(B, N)`` squared ranges (adaptive range), or None.
    Returns:
        ``words``: the listed devices in range as bits of their list positions.
    """
    return _slots(cand, count, pos, radius, alive, capacity, ranges)[:5]


def _slots(
    cand: Any, count: Any, pos: Any, radius: Any, alive: Any, capacity: int, ranges: Any = None
) -> tuple[Any, ...]:
    """:func:`slots` and the slots' list positions ``(B, N, K-1)`` (``C`` where none)."""
    import jax.numpy as jnp

    b, n, c = cand.shape
    flat = (cand + (jnp.arange(b, dtype=jnp.int32) * n)[:, None, None]).reshape(-1)

    def listed(x: Any) -> Any:  # (B, N) -> (B, N, C): the listed devices' values
        return x.reshape(-1).at[flat].get(mode="promise_in_bounds").reshape(b, n, c)

    dx = listed(pos[..., 0]) - pos[..., 0][..., None]
    dy = listed(pos[..., 1]) - pos[..., 1][..., None]
    dz = listed(pos[..., 2]) - pos[..., 2][..., None]
    d2 = (dx * dx + dy * dy) + dz * dz  # the cell search's and the numpy one's order
    k = jnp.arange(c, dtype=jnp.int32)
    ok = (k < count[..., None]) & (d2 <= (radius * radius)[:, None, None])
    ok = ok & listed(alive) & alive[..., None]
    if ranges is not None:
        ok = ok & (d2 <= jnp.minimum(ranges[..., None], listed(ranges)))
    words, degree = pack_bits(jnp, ok)
    at = lowest_in_words(jnp, words, degree, c, capacity - 1)  # list positions, c: none
    got = at < c
    ids = jnp.take_along_axis(cand, jnp.minimum(at, c - 1).astype(jnp.int32), axis=2)
    me = jnp.broadcast_to(jnp.arange(n, dtype=jnp.int64)[None, :, None], (b, n, 1))
    idx = jnp.concatenate([me, jnp.where(got, ids.astype(jnp.int64), me)], axis=2)
    valid = jnp.concatenate([jnp.ones((b, n, 1), bool), got], axis=2)
    overflow = jnp.any(degree > capacity - 1, axis=1)
    return idx, valid, overflow, degree, words, at


def positions_of(words: Any, degree: Any, c: int, capacity: int) -> Any:
    """``(B, N, K-1)`` the list positions of the slots ``1..K-1`` (``c`` past the last)."""
    import jax.numpy as jnp

    return lowest_in_words(jnp, words, degree, c, capacity - 1)


def carry_by_words(old_words: Any, old_tick: Any, at: Any, valid: Any, never: int) -> Any:
    """Arrival ticks ``(B, N, K-1)`` of the new slots from the old ones, one list apart of no
    rebuild: a new slot at list position ``p`` was an old edge iff bit ``p`` of the old
    bitmask is set, in old edge slot ``popcount(old bits below p)`` (valid slots are a prefix
    by ascending list position, as by ascending id).

    Args:
        old_words: ``(B, N, W)`` the previous tick's bitmask. old_tick: ``(B, N, K-1)``.
        at: ``(B, N, K-1)`` the new slots' list positions (:func:`positions_of`; ``C`` where
            none). valid: ``(B, N, K)`` the new slots. never: the tick of no arrival.
    """
    import jax
    import jax.numpy as jnp

    one = np.uint64(1)
    words = old_words.shape[2]
    p = jnp.minimum(at, words * 64 - 1)
    if words == 1:
        w, before = jnp.broadcast_to(old_words, p.shape), 0
    else:
        pc = jax.lax.population_count(old_words).astype(jnp.int64)
        wp = p // 64
        w = jnp.take_along_axis(old_words, wp, axis=2)
        before = jnp.take_along_axis(jnp.cumsum(pc, axis=2) - pc, wp, axis=2)
    pb = (p % 64).astype(jnp.uint64)
    hit = ((w >> pb) & one).astype(bool) & valid[:, :, 1:]
    slot = before + jax.lax.population_count(w & ((one << pb) - one)).astype(jnp.int64)
    slot = jnp.minimum(slot, old_tick.shape[2] - 1)
    return jnp.where(hit, jnp.take_along_axis(old_tick, slot, axis=2), never)


def search(
    pos: Any, radius: Any, alive: Any, plan: SearchPlan, ranges: Any = None
) -> tuple[Any, Any, Any, Any]:
    """The ``"verlet"`` method without a kept list (:class:`~.Search`): a list built now,
    then its slots (the simulator keeps the list over ticks instead)."""
    import jax.numpy as jnp

    cand, count, over, _ = build(pos, radius, alive, plan)
    idx, valid, overflow, degree, _ = slots(cand, count, pos, radius, alive, plan.capacity, ranges)
    return idx, valid, over | overflow, jnp.max(degree)
