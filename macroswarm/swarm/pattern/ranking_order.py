"""Keeping the order after failures: the survivors' ranks compacted in their order.

:func:`~.ranking.stable_ranks` with ``keep_order`` freezes, after a membership change, the
ranks :func:`compact_ranks` gives: each survivor's place among the holders of a rank, counted
along the shape's order (one chain of neighbours, or a two-armed shape's halves as one chain
through the leader, :func:`along_halves`) rather than along the tree.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...core import Field, as_field, mux, share
from ...core.backend import computed_if

__all__ = ["ORDERS", "along_halves", "compact_ranks", "halves_of"]

ORDERS = ("chain", "halves")
"""How a shape lays its ranks out, for :func:`~.ranking.stable_ranks`'s ``keep_order`` (a
shape's ``rank_order``): one chain of consecutive neighbours, or two from the leader (halves)."""


def compact_ranks(
    held: Field,
    follower: Field,
    tag: Any = 0,
    wanted: Field | None = None,
    floor: Field | None = None,
    monotone: bool = False,
) -> Field:
    """My place among the followers that hold a rank, in the order of those ranks: ``(B, N)``
    int, the number of holders whose rank is below mine (−1 where I hold none, or do not know
    it yet).

    After a membership change this is the survivors' old ranks compacted to ``0 .. m−1``, so
    that everyone keeps their order and moves as little as the shape allows. Computed along the
    order, not the tree: through each lower-ranked neighbour ``p``, ``p``'s count plus the
    holders in my range ranked from ``p`` to just below me, and the largest of those. A holder
    out of range can only be missed, so no candidate is too large, and the one through a
    neighbour whose holders up to me are all in range is exact: where every holder's
    predecessor in the order is in its range (consecutive ranks are neighbours, as on a formed
    ring), the counts are exact. The first holder (no holder ranked below it in range) counts 0.

    Only neighbours computing for the same ``tag`` (``(B, N)`` int, e.g. the allocation's
    epoch) are read, so that a new tag starts from scratch: the counts then only grow toward
    the true ones, each hop of a range's length along the order in one round. (Counts left from
    an earlier tag, or corrupted ones, would otherwise be kept by the largest-candidate rule
    and fade one rank a round.) Where the counts cannot be exact (a gap in the order wider than
    the range; shapes whose consecutive ranks lie apart) the result is not a permutation, and
    :func:`~.ranking.permutation_check` says so. Three integers sent; O(K²) work per device
    (K neighbour slots), independent of N.

    ``wanted`` (``(B, N)`` bool): where the counts are read this round; in a round where no
    device of the batch wants them, the O(K²) work is skipped and every count is −1. Give it
    only if every device with a tag whose counts will be read wants them, from the round its
    tag begins (then what a skipped round leaves is never read: a count is read only through
    neighbours of the same tag, and by devices that want it).

    ``floor`` (``(B, N)`` int, None: 0): the lowest rank of my chain. Only the holders ranked
    from it to below me count, so that several chains are counted at once with one message,
    each in its own range of ranks (a V's two arms, each from its tip inward: ``eager``
    re-forming in :func:`~.ranking.stable_ranks`). Computed where I am, not sent.

    ``monotone``: a count never drops within a tag (the larger of the new count and my last
    one of the same tag), so that once exact it stays exact while the holders move (a holder
    out of range can only be missed, so no count is ever too large, whatever moved; a holder
    that dies within the tag stays counted: the count is then never a permutation, and the
    allocation falls back on fresh ranks). With ``wanted``, a replica where no device wants the
    counts gets −1 everywhere in either branch, so that the memory does not depend on the
    batch.
    """
    xp = follower.xp
    has = follower & (held >= 0)
    # int32 in the message (ranks and epochs stay far below 2³¹): half the bytes to read
    i32 = np.int32
    key = Field(xp.where(has.data, held.data, -1).astype(i32))
    tag = Field(as_field(tag).data.astype(i32))
    minus = Field(xp.full(has.data.shape, -1, dtype=i32))

    def counts(kn: Any, valid: Any, gn: Any, tn: Any, k: Any, t: Any, *low: Any) -> Any:
        # self excluded: (B, N, K-1)
        r, g, v = kn[:, :, 1:], gn[:, :, 1:], valid[:, :, 1:]
        lo = v & (r >= 0) & (r < k[..., None])  # the holders in range ranked below me
        if low:  # ... in my chain
            lo = lo & (r >= low[0][..., None])
        ok = lo & (tn[:, :, 1:] == t[..., None]) & (g >= 0)  # ... with a count of my tag
        # through neighbour j: its count plus the holders in range ranked from it to below me
        between = (lo[:, :, None, :] & (r[:, :, None, :] >= r[:, :, :, None])).sum(
            axis=-1, dtype=i32
        )
        through = xp.where(ok, g + between, -1).max(axis=-1, initial=-1)
        first = ~lo.any(axis=-1)  # no holder ranked below me in range
        c = xp.where(first, 0, through).astype(i32)
        if monotone:  # never below my own last count of this tag (slot 0: myself)
            mine = valid[:, :, 0] & (tn[:, :, 0] == t) & (gn[:, :, 0] >= 0)
            c = xp.where(mine, xp.maximum(c, gn[:, :, 0]), c).astype(i32)
        return c

    def none(kn: Any, *_: Any) -> Any:
        return xp.full(kn.shape[:2], -1, dtype=i32)

    low = () if floor is None else (as_field(floor).data.astype(i32),)

    def step(nb: tuple) -> tuple:
        kn, gn, tn = nb  # the neighbours' ranks, counts and tags (last round)
        args = (kn.data, kn.mask, gn.data, tn.data, key.data, tag.data, *low)
        if wanted is None:
            c = counts(*args)
        else:
            c = computed_if(xp, xp.any(wanted.data), counts, none, *args)
            if monotone:  # a replica nobody in which wants them: as if skipped
                c = xp.where(xp.any(wanted.data, axis=-1, keepdims=True), c, -1)
        return key, Field(xp.where(has.data, c, -1).astype(i32)), tag

    return share((minus, minus, minus), step)[1]


def along_halves(rank: Any, n: Any) -> Any:
    """A two-armed shape's ranks by halves (:class:`~.shapes.VShape`, :class:`~.shapes.Line`:
    the first ``h = ceil(n/2)`` ranks on the first arm from the leader outward, the rest on the
    second) as places along one chain through the leader: the first arm's tip is 0, its front
    ``h − 1``, the second arm's front ``h``, its tip ``n − 1``. Consecutive places are
    neighbouring slots (the two fronts too: they flank the leader). Fields or arrays; −1 where
    ``rank`` is negative."""
    h = (n + 1) // 2
    where = mux if isinstance(rank, Field) else np.where
    return where(rank >= 0, where(rank >= h, rank, h - 1 - rank), -1)


def halves_of(place: Any, n: Any) -> Any:
    """The inverse of :func:`along_halves`: the rank, by halves for ``n`` followers, of each
    place along the chain through the leader (−1 where ``place`` is negative)."""
    return along_halves(place, n)  # the map is its own inverse
