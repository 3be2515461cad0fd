"""Maps keyed by device id, dense: ``present (B, N, M)`` bool and ``values (B, N, M, ...)``.

What ``C`` collects in formShape (id → relative position). O(M) per device, so O(N²) per
replica: use replicas (the B axis) for many swarms, not very large N.

Sets of ids (who the followers are) travel packed in bits, ``(B, N, ceil(M / 64))`` uint64
(:func:`pack_ids`, :func:`unpack_ids`, :func:`or_over` for a union over neighbours,
:func:`rank_in` for a rank in id order): 64 times less to send and to reduce than a bool map.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..core import Field, NbrField, as_field, mid
from ..core.backend import take_along
from ..core.slots import reduce
from ..core.types import FieldLike


class IdMap:
    """A map device id → value as two local fields (``present``, ``values``)."""

    __slots__ = ("present", "values")

    def __init__(self, present: Field, values: Field) -> None:
        self.present = present
        self.values = values

    @staticmethod
    def single(n_ids: int, value: FieldLike, key: Field | None = None) -> IdMap:
        """The map ``{key: value}`` at every device (``key`` defaults to ``mid()``).

        Args:
            n_ids: number of possible ids M (ids are 0..M-1).
            value: field ``(B, N, ...)``.
        """
        k = mid() if key is None else key
        xp = k.xp
        ids = xp.arange(n_ids)
        present = k.map(lambda a: a[..., None] == ids)
        v = as_field(value)
        vals = v.map(lambda a: xp.broadcast_to(a[:, :, None], a.shape[:2] + (n_ids,) + a.shape[2:]))
        return IdMap(present, vals)

    def merge(self, other: IdMap) -> IdMap:
        """Union; where both have an id, this map's value wins."""
        p = self.present | other.present
        sel = self.present.map(lambda a: a.reshape(a.shape + (1,) * (self.values.data.ndim - 3)))
        return IdMap(p, Field(sel.xp.where(sel.data, self.values.data, other.values.data)))

    @staticmethod
    def union_of(present: NbrField, values: NbrField) -> IdMap:
        """Union over the neighbour slots (self excluded) of maps held as neighbour fields;
        where several have an id, the lowest slot wins."""
        xp = present.xp
        p = present.data[:, :, 1:] & present.mask[:, :, 1:, None]  # (restricted to the scope)
        kk = p.shape[2]
        vd = values.data[:, :, 1:]
        if kk == 0:  # no neighbour slot: nothing received
            return IdMap(Field(p.any(axis=2)), Field(values.data[:, :, 0]))
        # the first slot holding each id, as a plain min over slot numbers (an argmax is a
        # variadic reduction, measured 2x slower on XLA CPU); int32 halves the traffic
        slot = xp.arange(kk, dtype=np.int32).reshape(1, 1, kk, 1)
        first = reduce(xp, "min", xp.where(p, slot, np.int32(kk)))  # (B, N, M); kk = none
        k = xp.minimum(first, kk - 1)
        idx = k[:, :, None].reshape(k.shape[:2] + (1,) + k.shape[2:] + (1,) * (vd.ndim - 4))
        picked = take_along(xp, vd, idx, axis=2)[:, :, 0]
        return IdMap(Field(first < kk), Field(picked))

    def get(self, key: FieldLike) -> tuple[Field, Field]:
        """``(present, value)`` at the given id field."""
        xp = self.present.xp
        kk = (
            key.data
            if isinstance(key, Field)
            else xp.broadcast_to(xp.asarray(key), self.present.data.shape[:2])
        )
        idx = kk[:, :, None]
        p = xp.take_along_axis(self.present.data, idx, axis=2)[:, :, 0]
        vd = self.values.data
        v = xp.take_along_axis(vd, idx.reshape(idx.shape + (1,) * (vd.ndim - 3)), axis=2)[:, :, 0]
        return Field(p), Field(v)


# -- id sets packed in bits: (B, N, W) uint64 words, id i at bit i % 64 of word i // 64 --------

WORD_BITS = 64
"""Ids per word of a packed id set."""


def n_words(n_ids: int) -> int:
    """Words W of a packed set of ``n_ids`` possible ids: ``ceil(n_ids / 64)``."""
    return -(-int(n_ids) // WORD_BITS)


def pack_ids(present: Field) -> Field:
    """The set of ids where ``present`` ``(B, N, M)`` is true, packed: ``(B, N, W)`` uint64.

    64 times less to send and to reduce than the bool map (a union of sets is a bitwise or).

    Example:
        >>> words = pack_ids(IdMap.single(49, 1.0).present)   # one bit per device
    """
    xp = present.xp
    a = present.data
    m = a.shape[-1]
    w = n_words(m)
    if xp is not np and 0 < w <= _SLICED_WORDS:
        return Field(_pack_runs(xp, a))
    if w * WORD_BITS != m:
        a = xp.concatenate([a, xp.zeros(a.shape[:-1] + (w * WORD_BITS - m,), bool)], axis=-1)
    bits = a.reshape(a.shape[:-1] + (w, WORD_BITS)).astype(np.uint64)
    weights = np.left_shift(np.uint64(1), np.arange(WORD_BITS, dtype=np.uint64))
    # the bits of a word are distinct powers of two: their sum is their bitwise or (exact)
    return Field((bits * xp.asarray(weights)).sum(axis=-1, dtype=np.uint64))


# Words up to which JAX packs in slices (:func:`_pack_runs`); beyond, the slices only added
# compilation time (the 1 000-drone V, id: 14.6 -> 19.9 s to compile, the same steady speed).
_SLICED_WORDS = 2


def _pack_runs(xp: Any, a: Any) -> Any:
    """JAX :func:`pack_ids` for a few words: each summed from slices of at most 32 ids, or-ed.

    XLA on CPU writes a longer reduction (a word's 64 bits) out whole before reducing it in
    windows, and a pad with a reshape to ``(W, 64)`` made it worse: at (80, 49, 49) 1.5 ms
    against 64 µs in slices, in a loop of that alone.
    """
    m = a.shape[-1]
    weights = np.left_shift(np.uint64(1), np.arange(WORD_BITS, dtype=np.uint64))
    zero = np.uint64(0)
    words = []
    for k in range(n_words(m)):
        word = None
        for lo in range(k * WORD_BITS, min(m, (k + 1) * WORD_BITS), 32):
            hi = min(m, lo + 32)
            bits = xp.asarray(weights[lo - k * WORD_BITS : hi - k * WORD_BITS])
            part = xp.where(a[..., lo:hi], bits, zero).sum(axis=-1, dtype=np.uint64)
            word = part if word is None else word | part
        words.append(word)
    return xp.stack(words, axis=-1)


def single_id(n_ids: int, key: Field | None = None) -> Field:
    """The packed set ``{key}`` ``(B, N, W)`` uint64 (``key`` defaults to ``mid()``)."""
    k = mid() if key is None else key
    xp = k.xp
    kd = k.data.astype(np.int64)
    word = xp.arange(n_words(n_ids), dtype=np.int64)
    bit = xp.left_shift(np.uint64(1), (kd % WORD_BITS).astype(np.uint64))
    return Field(xp.where(word == (kd // WORD_BITS)[..., None], bit[..., None], np.uint64(0)))


def unpack_ids(words: Field, n_ids: int) -> Field:
    """The bool map ``(B, N, M)`` of a packed id set ``(B, N, W)`` (M = ``n_ids``)."""
    xp = words.xp
    ids = np.arange(n_ids)
    w = xp.take(words.data, xp.asarray(ids // WORD_BITS), axis=-1)
    shift = xp.asarray((ids % WORD_BITS).astype(np.uint64))
    return Field(((w >> shift) & np.uint64(1)) == np.uint64(1))


def popcount(xp: Any, a: Any) -> Any:
    """Set bits of each uint64 in ``a``, int64."""
    if xp is np:
        return np.bitwise_count(a).astype(np.int64)
    import jax

    return jax.lax.population_count(a).astype(np.int64)


def count_ids(words: Field) -> Field:
    """How many ids a packed set ``(B, N, W)`` holds, ``(B, N)`` int64."""
    return Field(popcount(words.xp, words.data).sum(axis=-1))


def rank_in(words: Field, key: FieldLike | None = None) -> Field:
    """``key``'s rank in id order in a packed set ``(B, N)`` int64: the number of ids of the set
    below ``key``, or −1 where ``key`` is not in it (``key`` defaults to ``mid()``)."""
    xp = words.xp
    kf = key if isinstance(key, Field) else mid() if key is None else as_field(key)
    k = kf.data.astype(np.int64)
    wd = words.data
    word = xp.arange(wd.shape[-1], dtype=np.int64)
    q = (k // WORD_BITS)[..., None]
    r = (k % WORD_BITS).astype(np.uint64)[..., None]
    one = np.uint64(1)
    low = xp.left_shift(one, r) - one  # the bits below key's in key's word
    below = xp.where(word < q, wd, xp.where(word == q, wd & low, np.uint64(0)))
    mine = xp.where(word == q, (wd >> r) & one, np.uint64(0)).sum(axis=-1) == 1
    return Field(xp.where(mine, popcount(xp, below).sum(axis=-1), -1))


def or_over(nf: NbrField, include_self: bool = False) -> Field:
    """Bitwise or of an integer neighbour field ``(B, N, K, ...)`` over its valid slots
    (the union of packed id sets); empty → 0."""
    xp = nf.xp
    d = nf.data if include_self else nf.data[:, :, 1:]
    m = nf.mask if include_self else nf.mask[:, :, 1:]
    d = xp.where(m.reshape(m.shape + (1,) * (d.ndim - 3)), d, d.dtype.type(0))
    if xp is np:  # one reduction over the slots (an or is exact in any order)
        return Field(np.bitwise_or.reduce(d, axis=2))
    import jax

    return Field(jax.lax.reduce(d, d.dtype.type(0), jax.lax.bitwise_or, (2,)))


def first_true(mask: Any, count: int, xp: Any) -> Any:
    """The indices of the first ``count`` true entries of ``mask`` ``(..., C)`` along its last
    axis, in order: ``(..., count)`` int64, ``C`` where there are fewer.

    On JAX the mask is packed into words and the ``s``-th set bit found by counting bits (a
    popcount per word, then a 6-step binary search inside the word): ``O(count)`` per row,
    where a one-hot ``(..., C, count)`` comparison is materialised by XLA.
    """
    c = mask.shape[-1]
    s = np.arange(count, dtype=np.int64)
    n_true = mask.sum(axis=-1)[..., None]
    if c == 0:
        return xp.full(mask.shape[:-1] + (count,), 0, dtype=np.int64)
    if xp is np:
        order = np.argsort(~mask, axis=-1, kind="stable")
        if c < count:
            order = np.concatenate([order, np.full(order.shape[:-1] + (count - c,), c)], -1)
        return np.where(s < n_true, order[..., :count], c)
    import jax

    w = n_words(c)
    lead = mask.shape[:-1]
    m = xp.concatenate([mask, xp.zeros(lead + (w * WORD_BITS - c,), bool)], axis=-1)
    words = pack_ids(Field(m.reshape((-1, 1, w * WORD_BITS)))).data.reshape(lead + (w,))
    pc = popcount(xp, words)
    if w == 1:
        w_s, rest, base = words, xp.broadcast_to(xp.asarray(s), lead + (count,)), 0
    else:
        cum = xp.cumsum(pc, axis=-1)  # set bits in words 0..w
        k = xp.minimum((cum[..., None, :] <= s[:, None]).sum(axis=-1), w - 1)  # s's word
        w_s = xp.take_along_axis(words, k, axis=-1)
        rest = s - xp.take_along_axis(cum - pc, k, axis=-1)
        base = k * WORD_BITS
    one = np.uint64(1)
    lo = xp.zeros(lead + (count,), np.uint64)
    for step in (32, 16, 8, 4, 2, 1):
        mid_ = lo + np.uint64(step)
        below = jax.lax.population_count(w_s & ((one << mid_) - one)).astype(np.int64)
        lo = xp.where(below <= rest, mid_, lo)
    return xp.where(s < n_true, base + lo.astype(np.int64), c)
