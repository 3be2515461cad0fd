"""JAX all-pairs search (``"dense"``): every pair of a replica, for swarms up to a few hundred.

The ``K - 1`` lowest neighbour ids are picked by counting bits (:func:`lowest_ids`), not by
sorting. A degree above ``K - 1`` sets the replica's overflow flag.
"""

from __future__ import annotations

from typing import Any

from ....core.backend import computed_once
from .plan import SearchPlan


def search(
    pos: Any, radius: Any, alive: Any, plan: SearchPlan, ranges: Any = None
) -> tuple[Any, Any, Any, Any]:
    """``(idx (B,N,K) int64, valid, overflow (B,), max_degree ())`` inside jit."""
    w, degree = neighbour_words(pos, radius, alive, ranges)
    return slots_of(w, degree, plan.capacity)


def neighbour_words(pos: Any, radius: Any, alive: Any, ranges: Any = None) -> tuple[Any, Any]:
    """Every device's unit-disk neighbours as id bitmasks: ``(words (B, N, W) uint64, degree
    (B, N))``, bit ``j % 64`` of word ``j // 64`` set for neighbour ``j``, ``W = ceil(N / 64)``;
    with ``ranges`` ``(B, N)`` (squared, m²) only the pairs within both ranges (:mod:`.ranges`)."""
    import jax
    import jax.numpy as jnp

    n = pos.shape[1]
    # p_j - p_i at [j, i], one coordinate at a time: (B, N, N) arrays whose rows are
    # contiguous (not (B, N, N, 3) read with a stride of 3), the receiver i along the minor
    # axis, so that packing the senders j into words reduces over a major axis, vectorised
    # over the receivers (the same arithmetic: the pairs' distances are symmetric, bit for bit)
    x, y, z = pos[..., 0], pos[..., 1], pos[..., 2]
    dx, dy, dz = (c[:, :, None] - c[:, None, :] for c in (x, y, z))
    d2 = (dx * dx + dy * dy) + dz * dz
    ok = d2 <= (radius * radius)[:, None, None]  # [b, j, i]
    if ranges is not None:
        ok = ok & (d2 <= jnp.minimum(ranges[:, :, None], ranges[:, None, :]))
    # who is alive and the device itself are masks on the words, not on the N × N pairs
    w = pack_words(jnp, ok, 1)  # (B, W, N)
    senders = pack_words(jnp, alive, 1)  # (B, W)
    ids = jnp.arange(n)
    own = jnp.where(  # (W, N): each device's own bit (not packed from an N × N identity)
        (ids // 64)[None, :] == jnp.arange(w.shape[1])[:, None],
        jnp.uint64(1) << (ids % 64).astype(jnp.uint64),
        jnp.uint64(0),
    )
    w = jnp.where(alive[:, None, :], w & senders[:, :, None] & ~own[None], jnp.uint64(0))
    w = jnp.swapaxes(w, 1, 2)  # (B, N, W)
    return w, jax.lax.population_count(w).astype(jnp.int64).sum(axis=2)


def slots_of(w: Any, degree: Any, capacity: int) -> tuple[Any, Any, Any, Any]:
    """The slot layout ``(idx, valid, overflow, max_degree)`` of :func:`neighbour_words`."""
    import jax.numpy as jnp

    b, n, _ = w.shape
    ids = jnp.arange(n, dtype=jnp.int64)
    slots = capacity - 1
    # into memory once: XLA would otherwise repeat the bit search in each consumer (the slot
    # ids, the valid mask, the matching of the old slots): three times the search's cost
    best = computed_once(
        jnp, lambda _, w, d: lowest_in_words(jnp, w, d, n, slots), degree[0, 0], w, degree
    )
    selfs = jnp.broadcast_to(ids[None, :, None], (b, n, 1))
    nv = best < n
    idx = jnp.concatenate([selfs, jnp.where(nv, best, selfs)], axis=2)
    valid = jnp.concatenate([jnp.ones((b, n, 1), bool), nv], axis=2)
    overflow = jnp.any(degree > slots, axis=1)
    return idx, valid, overflow, jnp.max(degree)


def lowest_ids(jnp: Any, ok: Any, slots: int) -> tuple[Any, Any]:
    """The ``slots`` smallest ``j`` with ``ok[b, i, j]`` (``C = ok.shape[2]`` where fewer), and
    the counts of true values per row.

    ``ok`` is packed into 64-bit words; the ``s``-th set bit is found by counting set bits
    (a popcount per word, then a 6-step binary search inside the word) — no sort, no loop.
    """
    w, degree = pack_bits(jnp, ok)
    return lowest_in_words(jnp, w, degree, ok.shape[2], slots), degree


def pack_bits(jnp: Any, ok: Any) -> tuple[Any, Any]:
    """``ok`` ``(B, N, C)`` bool as 64-bit words ``(B, N, ceil(C / 64))`` and the row counts."""
    import jax

    # the words as sums of disjoint bits (no carry): one reduction that XLA fuses with the
    # computation of ``ok``; the row counts then come from the words (a popcount per word),
    # not from a second pass over ``ok`` (which would compute it once more)
    w = pack_words(jnp, ok, 2)
    return w, jax.lax.population_count(w).astype(jnp.int64).sum(axis=2)


def pack_words(jnp: Any, ok: Any, axis: int) -> Any:
    """``ok`` bool packed along ``axis`` (length C) into ``ceil(C / 64)`` 64-bit words, in its
    place: bit ``c % 64`` of word ``c // 64`` is ``ok[..., c, ...]``. The sum of disjoint bits
    reduces over ``axis`` where it lies (a major axis: vectorised over the minor ones)."""
    c = ok.shape[axis]
    words = -(-c // 64)
    bit = jnp.uint64(1) << jnp.arange(64, dtype=jnp.uint64)
    if words == 1:
        return jnp.expand_dims(_bit_sum(jnp, ok, axis, bit[:c]), axis)
    pad = [(0, 0)] * ok.ndim
    pad[axis] = (0, words * 64 - c)
    okp = jnp.pad(ok, pad).reshape((*ok.shape[:axis], words, 64, *ok.shape[axis + 1 :]))
    return _bit_sum(jnp, okp, axis + 1, bit)


_RUN = 32  # XLA's CPU compiler splits a longer reduction into windows, written out whole


def _bit_sum(jnp: Any, ok: Any, axis: int, bit: Any) -> Any:
    """The sum (= the or) of the disjoint ``bit`` ``(C,)`` where ``ok`` holds along ``axis``.

    Along a major axis in runs of at most 32, or-ed: XLA on CPU rewrites a reduction over more
    than 32 elements into a reduce-window that writes the bits out whole first. Along the minor
    axis the runs were slower than one sum, so it is one sum there (timings: bench/results/).
    """
    import jax

    c = ok.shape[axis]
    tail = (1,) * (ok.ndim - axis - 1)
    zero = jnp.uint64(0)
    runs = (
        [(0, c)] if axis == ok.ndim - 1 else [(lo, min(c, lo + _RUN)) for lo in range(0, c, _RUN)]
    )
    out = None
    for lo, hi in runs:
        part = jax.lax.slice_in_dim(ok, lo, hi, axis=axis)
        w = jnp.where(part, bit[lo:hi].reshape((hi - lo, *tail)), zero)
        s = w.sum(axis=axis, dtype=jnp.uint64)
        out = s if out is None else out | s
    return out


def lowest_in_words(jnp: Any, w: Any, degree: Any, c: int, slots: int) -> Any:
    """The ``slots`` lowest set bits of the bitmasks ``w`` ``(B, N, W)`` (``c`` where fewer)."""
    import jax

    b, n, words = w.shape
    one = jnp.uint64(1)
    s = jnp.arange(slots, dtype=jnp.int64)  # the slot: the s-th smallest neighbour id
    if words == 1:
        return jnp.where(s[None, None, :] < degree[..., None], _peeled(jnp, w[..., 0], slots), c)
    pc = jax.lax.population_count(w).astype(jnp.int64)
    cum = jnp.cumsum(pc, axis=2)  # set bits in words 0..w
    k = (cum[:, :, None, :] <= s[None, None, :, None]).sum(axis=3)  # the word holding s
    k = jnp.minimum(k, words - 1)
    before = jnp.take_along_axis(cum - pc, k, axis=2)
    w_s = jnp.take_along_axis(w, k, axis=2)
    rest = s[None, None, :] - before
    lo = jnp.zeros((b, n, slots), jnp.uint64)
    for step in (32, 16, 8, 4, 2, 1):
        mid = lo + jnp.uint64(step)
        below = jax.lax.population_count(w_s & ((one << mid) - one)).astype(jnp.int64)
        lo = jnp.where(below <= rest, mid, lo)
    j = k * 64 + lo.astype(jnp.int64)
    return jnp.where(s[None, None, :] < degree[..., None], j, c)


def _peeled(jnp: Any, word: Any, slots: int) -> Any:
    """The positions of the ``slots`` lowest set bits of ``word`` ``(B, N)`` uint64, peeled off
    one at a time: ``(B, N, slots)`` int64, 64 past the last set bit.

    One pass per slot over ``(B, N)`` (the lowest bit ``x & -x``, its position the popcount
    of the bits below it, then ``x & (x - 1)`` clears it), not the binary search's six
    popcounts per ``(B, N, slots)`` element.
    """
    import jax

    one = jnp.uint64(1)

    def peel(x: Any, _: Any) -> tuple[Any, Any]:
        low = x & (~x + one)
        return x & (x - one), jax.lax.population_count(low - one).astype(jnp.int64)

    _, at = jax.lax.scan(peel, word, None, length=slots, unroll=4)
    return jnp.moveaxis(at, 0, 2)
