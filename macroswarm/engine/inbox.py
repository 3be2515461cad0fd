"""The inboxes a round reads its neighbours' exports from (:class:`core.context.Inbox`).

Each implements the whole protocol: ``read`` (a path's values and mask), ``read_root`` (the
same outside every ``branch`` / ``align``, the mask within the in-range slots) and
``pickers`` (readers of one slot per leaf).

* :class:`~macroswarm.core.context.EmptyInbox`: nothing received (the first round, discovery);
* :class:`GatherInbox`: every neighbour's last committed export, gathered through a fixed
  neighbour table (a static network, no loss);
* :class:`RingInbox`: a lossy inbox with retention, for moving devices (below).

Messages: when a device fires in tick ``i`` its export is broadcast to the devices in range
(the neighbour slots of tick ``i``); each delivery is lost with probability D (a counter-based
draw of (replica seed, tick, receiver id, sender id)). A receiver reads, for every neighbour,
the last export it *received* from it, until that is older than the retention time; a neighbour
from which nothing fresh arrived is masked out.

Storage, without an N × N table:

* a ring of the exports of the last ``H`` ticks, ``(H, B, N, ...)`` per exported leaf, written
  whole at slot ``tick mod H`` every tick (``H = floor(retention / dt) + 1``, so an export still
  within retention is never overwritten). Without loss a single slot is enough (``H = 1``):
  what a receiver holds of a neighbour is then always the neighbour's last committed export
  (a delivery happens at every round while the edge exists, and a broken edge forgets);
* per edge slot ``(B, N, K-1)`` the tick of the last arrival (``NEVER`` when none).

When the topology changes, the per-edge arrival ticks are carried over to the new slots by
matching (receiver, sender) keys — sort + searchsorted on numpy; on JAX a bitmask of the old
neighbour ids and a popcount (up to 512 devices per replica), else one fused pass of selects
over a device's old slots — so loss and retention stay exact as devices move. A message sent
in tick ``i`` is read from tick ``i + 1`` on.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..core.backend import namespace_of, take_along, take_rows
from ..core.context import EmptyInbox
from ..core.random import hash_counters, stable_hash, to_uniform
from ..core.state import Export, Sent
from .commit import check_structure, missing_export

NEVER = -(2**62)  # arrival tick of an edge that never received anything
_LOSS = stable_hash("inbox.loss")

__all__ = [
    "NEVER",
    "EmptyInbox",
    "GatherInbox",
    "RingInbox",
    "carry_edges",
    "deliver",
    "empty_ring",
    "reading",
    "write_ring",
]


class GatherInbox:
    """Neighbours' last exports, gathered through a neighbour table.

    Args:
        export: path → :class:`~macroswarm.core.state.Sent` (value leaves ``(B, N, ...)``,
            domain mask ``(B, N)``) of every device.
        flat: ``(B, N, K-1)`` flat indices ``b * N + j`` of the neighbour in each slot.
        valid: ``(B, N, K)`` the real neighbours (slot 0, self, true): the in-range slots.
    """

    def __init__(self, export: Export, flat: Any, valid: Any) -> None:
        self.export = export
        self.flat = flat
        self.in_range = valid[:, :, 1:]
        self.xp = namespace_of(flat)

    def read(self, path: str, leaves: list[Any]) -> tuple[list[Any], Any]:
        """Neighbours' last export at ``path``: ``(values (B,N,K-1,...), mask)``."""
        if path not in self.export:
            raise missing_export(path)
        vals, mask = self.export[path]
        b, n = mask.shape
        out = [take_rows(self.xp, v.reshape((b * n,) + v.shape[2:]), self.flat) for v in vals]
        return out, take_rows(self.xp, mask.reshape(b * n), self.flat)

    def read_root(self, path: str, leaves: list[Any]) -> tuple[list[Any], Any]:
        """:meth:`read` of a path outside every ``branch`` / ``align``, its mask restricted to
        the in-range slots (the context does not restrict it again)."""
        out, mask = self.read(path, leaves)
        return out, mask & self.in_range

    def pickers(self, path: str, leaves: list[Any]) -> list[Any]:
        """Per leaf, ``pick(slot)``: the value at one slot ``(B, N)`` (0: ``leaves``' own),
        read from the exports directly (see :func:`one_slot`)."""
        vals, mask = self.export[path]
        b, n = mask.shape
        rows = [v.reshape((b * n,) + v.shape[2:]) for v in vals]
        return [one_slot(self.xp, r, self.flat, own) for r, own in zip(rows, leaves, strict=True)]


class RingInbox:
    """What every device received, read through its edge slots.

    Args:
        ring: path → :class:`~macroswarm.core.state.Sent` with a leading ``H`` axis (value
            leaves ``(H, B, N, ...)``, domain mask ``(H, B, N)``).
        flat: ``(B, N, K-1)`` flat indices ``(h·B + b)·N + sender`` into the ring.
        fresh: ``(B, N, K-1)`` edges whose last arrival is within retention (in-range slots
            only: :func:`reading`'s).
        senders_active: true where an export is only ever read from a device that was active
            (its program's root domain) when it wrote it: the simulator's, whose devices
            send only in the rounds they compute, alive. Then a root path's domain mask is
            true wherever ``fresh`` is, and :meth:`read_root` skips gathering it.
    """

    def __init__(self, ring: Export, flat: Any, fresh: Any, senders_active: bool = False) -> None:
        self.ring, self.flat, self.fresh = ring, flat, fresh
        self.senders_active = senders_active
        self.xp = namespace_of(flat)

    def read(self, path: str, leaves: list[Any]) -> tuple[list[Any], Any]:
        """Neighbours' last received export at ``path``: ``(values (B,N,K-1,...), mask)``."""
        out = self._values(path)
        return out, take_rows(self.xp, self.ring[path].mask.reshape(-1), self.flat) & self.fresh

    def read_root(self, path: str, leaves: list[Any]) -> tuple[list[Any], Any]:
        """:meth:`read` of a path outside every ``branch`` / ``align`` (exported by every
        active device, its domain mask the sender's activity): the same values and mask.

        The mask lies within the in-range slots (``fresh`` is built from them), so the
        context does not restrict it again; with ``senders_active`` it is ``fresh`` itself,
        one array for every root path."""
        if not self.senders_active:
            return self.read(path, leaves)
        return self._values(path), self.fresh

    def _values(self, path: str) -> list[Any]:
        if path not in self.ring:
            raise missing_export(path)
        return [
            take_rows(self.xp, v.reshape((-1,) + v.shape[3:]), self.flat)
            for v in self.ring[path].leaves
        ]

    def pickers(self, path: str, leaves: list[Any]) -> list[Any]:
        """Per leaf, ``pick(slot)``: the value at one slot ``(B, N)`` (0: ``leaves``' own),
        read from the ring directly (see :func:`one_slot`)."""
        rows = [v.reshape((-1,) + v.shape[3:]) for v in self.ring[path].leaves]
        return [one_slot(self.xp, r, self.flat, own) for r, own in zip(rows, leaves, strict=True)]


def one_slot(xp: Any, rows: Any, flat: Any, own: Any) -> Any:
    """``pick(slot)`` for one exported leaf: ``slot`` ``(B, N)`` int in ``0..K-1`` → the value
    ``(B, N, ...)`` at that slot: ``own`` at slot 0, ``rows[flat[..., slot - 1]]`` elsewhere.

    What a selection (``min_select``, :meth:`~macroswarm.core.values.NbrField.at`) reads of a
    received neighbour field: one row per device from the inbox, not the field's ``(B, N, K,
    ...)`` data, which XLA writes whole where it is built by concatenating the own value and
    the received ones (a tree rank's two wide messages, written whole for one slot read of
    each).
    """

    def pick(slot: Any) -> Any:
        if flat.shape[2] == 0:
            return own
        at = take_along(xp, flat, xp.maximum(slot - 1, 0)[..., None], axis=2)[..., 0]
        got = take_rows(xp, rows, at)
        got = got if got.dtype == own.dtype else got.astype(own.dtype)
        mine = (slot == 0).reshape(slot.shape + (1,) * (own.ndim - 2))
        return xp.where(mine, own, got)

    return pick


def empty_ring(xp: Any, export: Export, h: int) -> Export:
    """A ring of ``h`` ticks shaped like ``export`` (path → :class:`~macroswarm.core.state.Sent`,
    each array with a leading ``h`` axis), nothing valid."""
    return {
        p: Sent(
            tuple(xp.zeros((h,) + tuple(v.shape), v.dtype) for v in vals),
            xp.zeros((h,) + tuple(m.shape), bool),
        )
        for p, (vals, m) in export.items()
    }


def write_ring(xp: Any, ring: Export, export: Export, slot: Any, fire: Any = None) -> Export:
    """The ring with slot ``slot`` replaced by this tick's ``export``.

    With ``fire`` ``(B, N)`` (the lossless one-slot ring), only the devices that fired replace
    their entry: the slot then holds every device's last committed export.
    """
    if fire is not None:
        export = {
            p: Sent(
                tuple(
                    _where_dev(xp, fire, v, r[slot])
                    for v, r in zip(vals, ring[p].leaves, strict=True)
                ),
                _where_dev(xp, fire, m, ring[p].mask[slot]),
            )
            for p, (vals, m) in export.items()
            if p in ring
        } | {p: e for p, e in export.items() if p not in ring}
    check_structure(export, ring)
    out = {}
    for p, (vals, mask) in ring.items():
        new_vals, new_mask = export[p]
        if xp is np:
            for r, v in zip(vals, new_vals, strict=True):
                r[slot] = v
            mask[slot] = new_mask
            out[p] = Sent(vals, mask)
        else:
            import jax

            upd = jax.lax.dynamic_update_index_in_dim
            out[p] = Sent(
                tuple(
                    upd(r, v.astype(r.dtype), slot, 0) for r, v in zip(vals, new_vals, strict=True)
                ),
                upd(mask, new_mask, slot, 0),
            )
    return out


def _where_dev(xp: Any, cond: Any, new: Any, old: Any) -> Any:
    c = cond.reshape(cond.shape + (1,) * (new.ndim - 2))
    return xp.where(c, new, old)


def carry_edges(
    xp: Any,
    old_idx: Any,
    old_valid: Any,
    old_tick: Any,
    new_idx: Any,
    new_valid: Any,
    changed: bool = False,
) -> Any:
    """Arrival ticks ``(B, N, K-1)`` of the new edge slots, carried from the old ones.

    Args:
        old_idx, old_valid: the previous tick's slots ``(B, N, K_old)``.
        old_tick: ``(B, N, K_old - 1)`` last arrival per old edge slot.
        new_idx, new_valid: this tick's slots ``(B, N, K)``.
        changed: the caller knows the slots changed (JAX: match them without first checking
            whether they are the same; the result is the same either way).
    Returns:
        ``(B, N, K-1)``: the arrival tick of the same (receiver, sender) edge if it existed,
        else :data:`NEVER`.
    """
    if xp is np:
        return _carry_numpy(old_idx, old_valid, old_tick, new_idx, new_valid)
    import jax

    n = new_idx.shape[1]
    by_bits = n <= 64 * _MAX_WORDS and old_tick.shape[2] > 0
    carry = _carry_bits if by_bits else _carry_compare

    def match(_: Any) -> Any:
        return carry(xp, old_idx, old_valid, old_tick, new_idx, new_valid)

    if changed or old_idx.shape != new_idx.shape:
        return match(None)
    same = xp.array_equal(old_idx, new_idx) & xp.array_equal(old_valid, new_valid)
    return jax.lax.cond(same, lambda _: old_tick, match, None)


_MAX_WORDS = 8  # JAX: old slots as id bitmasks up to 512 devices per replica


def _carry_bits(xp: Any, old_idx, old_valid, old_tick, new_idx, new_valid) -> Any:
    """JAX, ``N <= 512``: each receiver's old neighbours as a bitmask of ids (``W`` 64-bit
    words); a new sender ``q`` was an old neighbour iff its bit is set, and its old slot is
    ``1 +`` the number of old neighbours with smaller ids (valid slots are a prefix in
    ascending id order, :mod:`macroswarm.sim.world.search.slots`): a popcount and one gather per
    new slot instead of the ``K - 1`` compares of :func:`_carry_compare` (timings:
    bench/bench_tick.py, bench/results/).
    """
    import jax

    one = np.uint64(1)
    q = new_idx[:, :, 1:]
    m = slot_words(xp, old_idx, old_valid)  # (B, N, W)
    if m.shape[2] == 1:
        w, before = xp.broadcast_to(m, q.shape), 0
    else:
        pc = jax.lax.population_count(m).astype(np.int64)
        wq = q // 64
        w = take_along(xp, m, wq, axis=2)
        before = take_along(xp, xp.cumsum(pc, axis=2) - pc, wq, axis=2)
    qb = (q % 64).astype(np.uint64)
    hit = ((w >> qb) & one).astype(bool) & new_valid[:, :, 1:]
    slot = before + jax.lax.population_count(w & ((one << qb) - one)).astype(np.int64)
    slot = xp.minimum(slot, old_tick.shape[2] - 1)
    return xp.where(hit, take_along(xp, old_tick, slot, axis=2), NEVER)


def slot_words(xp: Any, idx: Any, valid: Any) -> Any:
    """The neighbours held in a slot layout (slots ``1..``) as id bitmasks ``(B, N, W)`` uint64:
    bit ``j % 64`` of word ``j // 64`` set for neighbour ``j``, ``W = ceil(N / 64)`` (JAX)."""
    b, n, _ = idx.shape
    words = -(-n // 64)
    one, zero = np.uint64(1), np.uint64(0)
    j, v = idx[:, :, 1:], valid[:, :, 1:]
    bit = one << (j % 64).astype(np.uint64)
    if words == 1:  # distinct ids: the bits are disjoint, their sum is their or
        return xp.where(v, bit, zero).sum(axis=2)[..., None]
    at = v[..., None] & ((j // 64)[..., None] == xp.arange(words))
    return xp.where(at, bit[..., None], zero).sum(axis=2)


def _carry_compare(xp: Any, old_idx, old_valid, old_tick, new_idx, new_valid) -> Any:
    """JAX: find each new (receiver, sender) edge among the receiver's old slots.

    One select per old slot, unrolled: XLA fuses the chain into a single pass over the new
    slots, where an all-pairs ``(B, N, K-1, K-1)`` comparison materialises its whole tensor and
    a per-row binary search is a loop of gathers (timings: bench/results/).
    """
    q = new_idx[:, :, 1:]
    t = xp.full(q.shape, NEVER, dtype=np.int64)
    for j in range(1, old_idx.shape[2]):
        hit = (q == old_idx[:, :, j : j + 1]) & old_valid[:, :, j : j + 1]
        t = xp.where(hit, old_tick[:, :, j - 1 : j], t)
    return xp.where(new_valid[:, :, 1:], t, NEVER)


def _carry_numpy(old_idx, old_valid, old_tick, new_idx, new_valid) -> np.ndarray:
    if (
        old_idx.shape == new_idx.shape
        and np.array_equal(old_idx, new_idx)
        and np.array_equal(old_valid, new_valid)
    ):
        return old_tick
    if not old_valid[:, :, 1:].any():  # no old edges (a first tick, no edge slots): none carry
        return np.full(new_idx[:, :, 1:].shape, NEVER, dtype=np.int64)
    b, n, _ = new_idx.shape
    rows = np.arange(b * n, dtype=np.int64).reshape(b, n, 1) * (n + 1)
    okey = (rows + np.where(old_valid[:, :, 1:], old_idx[:, :, 1:], n)).ravel()
    nkey = (rows + new_idx[:, :, 1:]).ravel()
    pos = np.searchsorted(okey, nkey)
    np.minimum(pos, okey.size - 1, out=pos)
    found = (okey[pos] == nkey).reshape(b, n, -1) & new_valid[:, :, 1:]
    return np.where(found, old_tick.ravel()[pos].reshape(found.shape), NEVER)


def deliver(
    xp: Any,
    edge_tick: Any,
    idx: Any,
    valid: Any,
    fire: Any | None,
    tick: Any,
    seeds: Any,
    ids: Any,
    loss: Any | None,
) -> tuple[Any, Any, Any]:
    """Record this tick's deliveries.

    Args:
        edge_tick: ``(B, N, K-1)`` last arrivals. idx, valid: this tick's slots ``(B, N, K)``.
        fire: ``(B, N)`` devices that sent (fired) this tick, or None when all did. tick: the
            tick number.
        seeds: ``(B,)``. ids: ``(B, N)``. loss: ``(B,)`` loss probabilities, or None for none.
    Returns:
        ``(edge_tick', sent (B,), delivered (B,))``: the counts are this tick's attempted and
        successful deliveries per replica.
    """
    b, n, k = idx.shape
    snd = idx[:, :, 1:]
    sent = valid[:, :, 1:]
    if fire is not None:  # None: every device fired (no gather of the senders' flags)
        flat = snd + (xp.arange(b, dtype=snd.dtype) * n)[:, None, None]
        sent = sent & take_rows(xp, fire.reshape(-1), flat)
    n_sent = _count(sent)
    if loss is None:
        return xp.where(sent, tick, edge_tick), n_sent, n_sent
    h = hash_counters(xp, seeds[:, None, None], tick, np.int64(_LOSS), ids[:, :, None], snd)
    ok = sent & (to_uniform(xp, h) >= loss[:, None, None])
    return xp.where(ok, tick, edge_tick), n_sent, _count(ok)


def _count(edges: Any) -> Any:
    """``(B,)`` int64: the true entries of ``edges`` ``(B, N, K-1)`` per replica.

    Per device first, in int32: summed over both axes at once, XLA on CPU wrote the edges out
    as int64 and reduced them in windows.
    """
    return edges.sum(axis=2, dtype=np.int32).sum(axis=1, dtype=np.int64)


def reading(
    xp: Any,
    edge_tick: Any,
    idx: Any,
    valid: Any,
    tick: Any,
    h: int,
    max_age: Any,
    flat: Any = None,
) -> tuple[Any, Any]:
    """``(flat, fresh)`` for a :class:`RingInbox` at tick ``tick``.

    Args:
        max_age: ``(B,)`` the retention in ticks (an export that arrived ``a <= max_age`` ticks
            ago is still valid).
        flat: with one ring slot (``h == 1``), ``ring_rows(xp, idx, dtype)`` if the caller
            has it (the slots did not change since it was computed), else None.
    """
    b, n, _ = idx.shape
    age = tick - edge_tick
    fresh = valid[:, :, 1:] & (age <= max_age[:, None, None]) & (age >= 1)
    dt = ring_index_dtype(xp, h * b * n)
    if h == 1:  # one ring slot: no modulo (an integer division per edge)
        return (ring_rows(xp, idx, dt) if flat is None else flat), fresh
    slot = (xp.where(fresh, edge_tick, 0) % h).astype(dt, copy=False)
    return slot * (b * n) + ring_rows(xp, idx, dt), fresh


def ring_rows(xp: Any, idx: Any, dtype: Any) -> Any:
    """``(B, N, K-1)`` the rows ``b·N + sender`` of the senders in ``idx``'s slots ``1..K-1``:
    :func:`reading`'s ``flat`` for a one-slot ring, and for any ring where nothing is fresh."""
    b, n, _ = idx.shape
    rows = xp.arange(b, dtype=dtype)[:, None, None] * n
    return rows + idx[:, :, 1:].astype(dtype, copy=False)  # (numpy: int64 already, no copy)


def ring_index_dtype(xp: Any, entries: int) -> Any:
    """The dtype of :func:`reading`'s ``flat`` into a ring of ``entries`` rows: int32 on JAX
    where they fit (its gathers take int32 indices: int64 ones were converted in every read,
    and the carried table is half the bytes), else int64."""
    return np.dtype(np.int32 if xp is not np and entries < 2**31 else np.int64)
