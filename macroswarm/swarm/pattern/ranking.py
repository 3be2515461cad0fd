"""Scalable slot allocation: ranks from subtree sizes along the gradient tree (O(K) per device).

:data:`id_based` and :data:`distance_based` ship an id-indexed map of the whole swarm in every
message (O(N) per device, O(K·N) work per round). :data:`tree_ranked` does not know the swarm:

1. **Live ranks** (:func:`tree_ranks`): every device's parent is its lowest-potential
   neighbour (as in ``C``); ``C(sum)`` gives each device the number of followers in its
   subtree. A device whose own rank is ``s`` (the leader: none) numbers its subtree
   ``s, s+1, ...``: itself first, then its children's ranges one after the other in id order.
   Each device exports, for its children, their ids and the starts of their ranges (two
   ``W``-vectors of int32, W = ``width``, 32 by default), and reads its own
   start in its parent's: a depth-first (pre-order) numbering, distinct and exactly
   ``0 .. n−1`` once the tree is stable.
2. **Freezing** (:func:`stable_ranks`): live ranks change whenever a subtree moves to another
   parent, which happens all the time in a moving swarm. The leader *freezes* an allocation
   once the live ranks it collects are a permutation of ``0 .. n−1`` (it checks ``C(sum)`` of
   the ranks' 64-bit fingerprints against that of ``0 .. n−1``), broadcasting an epoch;
   every follower latches its live rank when it first hears the epoch frozen, and keeps it;
   followers hold still until the leader has seen every latched rank (a "go"), so that nobody
   changes the tree under those still latching. The leader broadcasts the last epoch that had
   its go, through the epochs after it, so that a follower cut off while the go spread takes
   its slot when it hears of it, whatever epoch the leader is in by then. The leader keeps
   checking the latched ranks the same way; when they stop being a permutation of ``0 .. n−1`` (a
   membership change, a collision from latching while the tree changed, a corrupted state)
   for ``settle`` seconds, it opens a new epoch and the followers track the live ranks again
   until the next freeze. Hysteresis by time: a subtree missing for a few rounds does not
   re-rank anybody.

Everything sent is O(W): two ``W``-vectors of int32 and a dozen scalars per device, whatever
N is. Self-stabilising: from any state the gradient settles in D rounds (D = hop diameter), the
sizes and live ranks in about 2·D more, and a bad frozen allocation is dropped ``settle``
seconds after the checks see it.

The check is a fingerprint: the wrapping sum of a 64-bit hash of each rank. A wrong multiset of
ranks passes it with a chance of about 2⁻⁶⁴, whatever n (sums of ``1, r, r², r³``, the check
before, were exact only up to n ≈ 70 000 in float64, took four numbers per device, and pass
e.g. ``{1, 2, 9, 10}`` in place of ``{0, 4, 7, 11}``, whose sums agree up to the cube).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any, ClassVar

import numpy as np

from ...core import (
    Field,
    NbrField,
    as_field,
    delta_time,
    mid,
    mux,
    nbr,
    rep,
    share,
    timestamp,
)
from ...core.backend import computed_if, computed_once, prefix_sum, take_along
from ...core.random import hash_counters, stable_hash
from ...lib import Descent, broadcast_along
from ...lib import descent as lib_descent
from ...lib.accumulation import parent_along
from ...lib.distances import DistanceMetric, hops
from ...lib.idmap import first_true

__all__ = [
    "ORDERS",
    "TreeRanked",
    "permutation_check",
    "stable_ranks",
    "collect_sum",
    "compact_ranks",
    "sticky_parent",
    "tree_ranked",
    "tree_ranks",
    "along_halves",
    "halves_of",
]


def sticky_parent(potential: Field, descent: Descent | None = None) -> Field:
    """My parent in the tree, ``(B, N)`` int (−1 at the root and where none): the neighbour
    with the smallest potential, but kept while it is still a neighbour with a smaller
    potential than mine (hysteresis: a moving swarm changes parents only when a link breaks,
    and every parent change re-numbers a subtree). Self-stabilising: a kept parent has a
    strictly smaller potential, so the parent relation stays acyclic. The fresh parent is
    ``descent``'s choice (:func:`~macroswarm.lib.find_parent`); None: the descent of
    ``potential`` by hops (the neighbour of smallest potential).
    """
    return _sticky(potential, descent)[0]


def _sticky(potential: Field, descent: Descent | None) -> tuple[Field, Field]:
    """:func:`sticky_parent` and the parent's slot, ``(B, N)`` int (0 where no parent)."""
    along = lib_descent(potential, hops) if descent is None else descent
    fresh, fresh_slot = parent_along(potential, along)
    pot = along.potential
    ids = nbr(mid())
    slot: list[Field] = []

    def step(prev: Field) -> Field:
        # the previous parent's slot, if it is still a neighbour below me (ids are distinct)
        miss = mux((ids == prev) & (pot < potential), 0, 1)
        k, none = miss.min_slot(include_self=False)
        keep = (prev >= 0) & ~none & (miss.at(k) == 0) & (potential > 0.0)
        slot.append(mux(keep, k, fresh_slot))
        return mux(keep, prev, fresh)

    return rep(-1, step), slot[-1]


def collect_sum(parent: Field, local: Field, children: NbrField | None = None) -> Field:
    """``C(sum)`` along an explicit parent relation: ``local`` plus the children's last
    aggregates, ``(B, N, ...)`` like ``local``. ``children``: ``nbr(parent) == mid()`` if
    already at hand (several sums along one tree share it)."""
    mine = tree_children(parent) if children is None else children
    return share(local, lambda v: local + mux(mine, v, 0).sum(include_self=False))


def tree_children(parent: Field) -> NbrField:
    """``nbr(parent) == mid()``: which neighbours are my children, ``(B, N, K)`` bool."""
    return nbr(parent) == mid()


def tree_ranks(
    potential: Field, follower: Field, width: int = 32, descent: Descent | None = None
) -> tuple[Field, Field, Field]:
    """Live pre-order ranks along the tree of ``potential`` (no freezing).

    Args:
        potential: ``(B, N)`` the formation's potential (0 at the leader).
        follower: ``(B, N)`` bool, the devices that take a slot.
        width: W, the most children a device numbers (its message holds W ids and W range
            starts, int32); children beyond the W lowest ids get no rank while they are.
        descent: the descent of ``potential`` (:func:`~macroswarm.lib.descent`), whose
            choice the fresh parents are (:func:`sticky_parent`); None: chosen here.
    Returns:
        ``(rank, size, parent)``: ``(B, N)`` int, my rank (−1 where unknown or not a
        follower); ``(B, N)`` float, the number of followers in my subtree (at the leader: all
        it reaches); ``(B, N)`` int, my parent (:func:`sticky_parent`).
    """
    return _tree(potential, follower, width, descent)[:3]


def _tree(
    potential: Field, follower: Field, width: int, descent: Descent | None
) -> tuple[Field, Field, Field, NbrField]:
    """:func:`tree_ranks` and the tree's :func:`tree_children`."""
    xp = follower.xp
    me = mid()
    parent, p_slot = _sticky(potential, descent)
    children = tree_children(parent)
    size = collect_sum(parent, mux(follower, 1.0, 0.0), children)
    nb_size, nb_id = nbr((size, me))
    child = children.data[:, :, 1:] & children.mask[:, :, 1:]  # (B, N, K-1)
    child_size = xp.where(child, nb_size.data[:, :, 1:], 0.0).astype(np.int32)
    # computed once into memory: XLA fused the prefix sums and the bit search into each of
    # their consumers (the offers, every round of the share below), a third of the tick
    has, w_before, w_ids = computed_once(
        xp, lambda _, c, s, i: _places(xp, c, s, i, width), parent.data[0, 0], child,
        child_size, nb_id.data[:, :, 1:],
    )  # fmt: skip
    root = potential == 0.0

    def step(state: tuple) -> tuple:
        offers, ids, _ = state  # neighbour fields: (B, N, K, W) each
        # my parent's message, read at its slot alone (the slot sticky_parent found it at);
        # reading all K neighbours' two W-vectors cost most of the tick (2 × 17 MB at B = 80,
        # N = 49, K = 33)
        hit = (parent.data >= 0)[..., None]
        p_offers = xp.where(hit, offers.at(p_slot).data, -1)
        p_ids = xp.where(hit, ids.at(p_slot).data, -1)
        match = (p_ids == me.data[..., None]) & (p_offers >= 0)
        found = match.any(axis=-1) & (parent.data >= 0)
        start = xp.where(match, p_offers, 0).sum(axis=-1)
        rank = xp.where(found & follower.data & ~root.data, start, -1)
        base = xp.where(root.data, 0, rank + 1).astype(np.int32)  # my children's ranges begin
        ok = (root.data | (rank >= 0))[..., None] & has
        new_offers = xp.where(ok, base[..., None] + w_before, -1).astype(np.int32)
        return Field(new_offers), Field(xp.where(ok, w_ids, -1).astype(np.int32)), Field(rank)

    minus = Field(xp.full(follower.data.shape + (width,), -1, dtype=np.int32))
    _, _, rank = share((minus, minus, -1), step)
    return rank, size, parent, children


def _places(xp: Any, child: Any, child_size: Any, ids: Any, width: int) -> tuple:
    """Where my children's ranges go in my W-wide message: ``(has, before, ids)`` ``(B, N, W)``
    — entry ``j`` is my ``j``-th child in id order (neighbour slots are in id order): whether
    there is one, the sizes of the children before it, its id (−1 where none)."""
    if child.shape[2] == 0:  # no neighbour slot: no child
        no = xp.zeros(child.shape[:2] + (width,), bool)
        return no, xp.zeros(no.shape, np.int32), xp.full(no.shape, -1, np.int64)
    # the sizes of the children before each slot, and the j-th child's slot (the j-th true
    # of `child`, found by counting bits: a (B, N, K-1, W) one-hot was written whole), K-1
    # where there is no j-th child: each into memory once (XLA repeated the scan and the bit
    # search in every consumer, for every element a gather read)
    before = computed_once(
        xp, lambda _, c: prefix_sum(xp, c, axis=-1) - c, child_size[0, 0, 0], child_size
    )
    slot = computed_once(xp, lambda _, c: first_true(c, width, xp), child_size[0, 0, 0], child)
    has = slot < child.shape[2]
    at_slot = xp.minimum(slot, child.shape[2] - 1)
    w_before = xp.where(has, take_along(xp, before, at_slot, axis=2), 0)
    w_ids = xp.where(has, take_along(xp, ids, at_slot, axis=2), -1)
    return has, w_before, w_ids


ORDERS = ("chain", "halves")
"""How a shape lays its ranks out, for :func:`stable_ranks`'s ``keep_order`` (a shape's
``rank_order``): one chain of consecutive neighbours, or two from the leader (halves)."""

# where a frozen allocation's ranks come from (one byte in the leader's broadcast)
_LIVE, _KEPT, _COMPACT = np.int8(0), np.int8(1), np.int8(2)

_FINGERPRINT = stable_hash("ranking.permutation_check")


def _fingerprint(xp: Any, rank: Any) -> Any:
    """A rank's 64-bit fingerprint (uint64), the same on both backends."""
    return hash_counters(xp, rank, np.int64(_FINGERPRINT))


@lru_cache(maxsize=8)
def _expected(n_max: int) -> np.ndarray:
    """``(n_max + 1,)`` uint64: the wrapping sum of the fingerprints of ``0 .. n−1`` for every
    ``n`` from 0 to ``n_max`` (read-only; computed once per swarm size, not in every round's
    three checks)."""
    sums = np.cumsum(_fingerprint(np, np.arange(n_max, dtype=np.int64)), dtype=np.uint64)
    table = np.concatenate([np.zeros(1, np.uint64), sums])
    table.flags.writeable = False
    return table


def permutation_check(
    parent: Field, valid: Field, rank: Field, n: Field, children: NbrField | None = None
) -> Field:
    """At the root: whether the valid ranks it collects are exactly ``0 .. n−1``, ``(B, N)``
    bool (elsewhere: whether its subtree's are; the root's is what matters).

    ``C(sum)`` along ``parent`` of each valid rank's 64-bit fingerprint (a hash; sums wrap
    modulo 2⁶⁴, so they are exact for any n), against the sum of the fingerprints of
    ``0 .. n−1``. Any other multiset of ranks (a rank missing, twice, out of range, a subtree
    counted twice while it changes parents) passes with a chance of about 2⁻⁶⁴. One uint64
    per device is sent and summed. ``n`` outside ``0 .. N`` (N devices per replica) never
    passes. ``children``: the tree's :func:`tree_children`, if at hand.
    """
    xp = rank.xp
    h = xp.where(valid.data, _fingerprint(xp, rank.data), np.uint64(0))
    got = collect_sum(parent, Field(h), children).data
    size = int(rank.data.shape[1])
    count = n.data
    want = xp.asarray(_expected(size))[xp.clip(count, 0, size)]
    return Field((count >= 0) & (count <= size) & (got == want))


def compact_ranks(held: Field, follower: Field, tag: Any = 0, wanted: Field | None = None) -> Field:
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
    :func:`permutation_check` says so. Three integers sent; O(K²) work per device (K neighbour
    slots), independent of N.

    ``wanted`` (``(B, N)`` bool): where the counts are read this round; in a round where no
    device of the batch wants them, the O(K²) work is skipped and every count is −1. Give it
    only if every device with a tag whose counts will be read wants them, from the round its
    tag begins (then what a skipped round leaves is never read: a count is read only through
    neighbours of the same tag, and by devices that want it).
    """
    xp = follower.xp
    has = follower & (held >= 0)
    # int32 in the message (ranks and epochs stay far below 2³¹): half the bytes to read
    i32 = np.int32
    key = Field(xp.where(has.data, held.data, -1).astype(i32))
    tag = Field(as_field(tag).data.astype(i32))
    minus = Field(xp.full(has.data.shape, -1, dtype=i32))

    def counts(kn: Any, valid: Any, gn: Any, tn: Any, k: Any, t: Any) -> Any:
        # self excluded: (B, N, K-1)
        r, g, v = kn[:, :, 1:], gn[:, :, 1:], valid[:, :, 1:]
        lo = v & (r >= 0) & (r < k[..., None])  # the holders in range ranked below me
        ok = lo & (tn[:, :, 1:] == t[..., None]) & (g >= 0)  # ... with a count of my tag
        # through neighbour j: its count plus the holders in range ranked from it to below me
        between = (lo[:, :, None, :] & (r[:, :, None, :] >= r[:, :, :, None])).sum(
            axis=-1, dtype=i32
        )
        through = xp.where(ok, g + between, -1).max(axis=-1, initial=-1)
        first = ~lo.any(axis=-1)  # no holder ranked below me in range
        return xp.where(first, 0, through).astype(i32)

    def none(kn: Any, *_: Any) -> Any:
        return xp.full(kn.shape[:2], -1, dtype=i32)

    def step(nb: tuple) -> tuple:
        kn, gn, tn = nb  # the neighbours' ranks, counts and tags (last round)
        args = (kn.data, kn.mask, gn.data, tn.data, key.data, tag.data)
        if wanted is None:
            c = counts(*args)
        else:
            c = computed_if(xp, xp.any(wanted.data), counts, none, *args)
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


def stable_ranks(
    potential: Field,
    leader: Field,
    follower: Field,
    settle: float = 30.0,
    metric: DistanceMetric | None = hops,
    width: int = 32,
    recheck: float = 20.0,
    descent: Descent | None = None,
    keep_order: bool = False,
    order: str = "chain",
) -> tuple[Field, Field]:
    """Ranks that are frozen once formed and re-allocated only when they stop being valid.

    Args:
        potential: ``(B, N)`` the formation's potential. leader: ``(B, N)`` bool.
        follower: ``(B, N)`` bool, the devices that take a slot.
        settle: seconds without a follower count at (or within) the frozen one after which the
            membership has changed: a new epoch.
        metric: the potential's metric (for the broadcast).
        width: the most children a device numbers (see :func:`tree_ranks`).
        recheck: seconds (plus four round trips along the tree's height, the time latching
            and checking take) without the frozen ranks passing :func:`permutation_check` after
            which they are redone (collisions from latching while the tree changed, corrupted
            state).
        descent: the neighbour each device reads along ``potential`` (for the leader's
            broadcast), already chosen (:func:`~macroswarm.lib.descent`); None: chosen here.
        keep_order: after a membership change, freeze the survivors' ranks compacted in
            their order (:func:`compact_ranks`) when they pass the check, in place of fresh
            live ranks (whose pre-order follows the new tree, not the shape: on a formed ring
            they send the survivors across it). The live ranks are then taken only if the
            compacted ones have not passed within ``settle`` s plus four trips along the
            tree's height of the new epoch. For shapes whose consecutive ranks are neighbours
            once formed, in one chain or two (``order``).
        order: how the shape lays its ranks out (its ``rank_order``, :data:`ORDERS`):
            ``"chain"``, one chain of consecutive neighbours (a ring); ``"halves"``, two chains
            from the leader, the first ``ceil(n/2)`` ranks and the rest (a V's or a line's two
            arms, :class:`~.shapes.VShape`'s ``arms="halves"``): the survivors are compacted
            along one chain through the leader, from the first arm's tip to the second's
            (:func:`along_halves`), and the chain cut in halves again for their number, which
            the leader broadcasts (one integer more): everyone keeps its order along the
            chain, and only a few cross from one arm to the other, beside the leader.
            (Compacting each arm on its own sends the longer arm's surplus across the shape:
            out of everyone's range for minutes, so the leader re-allocates without it, then
            again when it is back; measured on the 49- and 1 000-drone V.)
    Returns:
        ``(rank, n)``: ``(B, N)`` int, my rank (−1 if none), and ``(B, N)`` int, the number
        of followers the ranks are for.
    """
    if order not in ORDERS:
        raise ValueError(
            f"order must be one of {ORDERS} (how the shape lays its ranks out), got {order!r}"
        )
    live, size, parent, children = _tree(potential, follower, width, descent)
    root = leader & (potential == 0.0)
    n_now = Field(size.data.astype(np.int64))
    live_ok = permutation_check(parent, live >= 0, live, n_now, children)
    dt = delta_time()
    # the tree's height (at the root): latching and checking take a few trips along it
    height = share(
        potential,
        lambda v: mux(
            children.any(include_self=False),
            mux(children, v, -np.inf).max(include_self=False),
            potential,
        ),
    )
    height = mux(height < np.inf, height, 0.0)
    now = timestamp()

    def step(state: tuple) -> tuple:
        epoch, frozen, keep, n_fz, went, n_went, bad_for, full_at, small_at, opened = state[:10]
        lat_e, lat_r, (o_r, o_n) = state[10:]
        # two arms by halves: compacted along the chain through the leader, for the count
        # the leader has now (which it says too)
        halves = keep_order and order == "halves"
        # what the leader says (its state of the previous round, and its count), along the
        # potential; keep: where the frozen ranks come from (0 live, 1 the slots kept,
        # 2 compacted)
        says = (epoch, frozen, keep, n_fz, went, n_went) + ((n_now,) if halves else ())
        heard = broadcast_along(potential, says, metric, descent=descent)
        h_epoch, h_frozen, h_keep, h_n, h_went, h_n_went = heard[:6]
        latched = follower & h_frozen & (lat_e == h_epoch) & (lat_r >= 0) & (lat_r < h_n)
        frozen_ok = permutation_check(parent, latched, lat_r, h_n, children)
        # the leader's step: the counts it collects jump while subtrees change parents, so
        # the membership has changed only if no count in `settle` s reached (or stayed
        # within) the frozen one; a frozen allocation that fails the permutation check for
        # `recheck` seconds of rounds where the tree's count is right (collisions, corrupted
        # state, followers that could not latch)
        # is redone as well
        reset = ~frozen
        told = n_now == n_fz  # the tree's count is right: the check means something
        bad_for2 = mux(reset | frozen_ok, 0.0, mux(told, bad_for + dt, bad_for))
        full_at2 = mux(reset | (n_now >= n_fz), now, full_at)
        small_at2 = mux(reset | (n_now <= n_fz), now, small_at)
        expire = frozen & (
            (now - full_at2 > settle)
            | (now - small_at2 > settle)
            | (bad_for2 > recheck + 4.0 * height * dt)
        )
        # a new epoch keeps the slots followers fly to when they still are a permutation for
        # the count (a spurious epoch, e.g. a subtree cut off a while): no reshuffle
        kept_ok = permutation_check(parent, follower & (o_r >= 0), o_r, n_now, children)
        compact = None
        if keep_order:
            # the counts are read while the leader's epoch is open and by followers latching
            # them: from the epoch's first round at each device (its tag) until it has
            # latched; skipped (a batch-wide branch) once every device of the batch has
            wanted = ~h_frozen | ((h_keep == _COMPACT) & (lat_e != h_epoch))
            if halves:
                place = compact_ranks(along_halves(o_r, o_n), follower, h_epoch, wanted)
                compact = halves_of(place, heard[6])
            else:
                compact = compact_ranks(o_r, follower, h_epoch, wanted)
            # (an opening time in the future is corrupted state: counted from now)
            since = now - mux(opened > now, now, opened)
            # the check sums what the subtrees computed up to a height's rounds ago: it is
            # about this epoch's counts only once the epoch went down and the sums came back up
            # (counts of the epoch before, exact for the new members by then, passed it at
            # once while the followers' counts of the new epoch were still growing: they
            # latched those, and every epoch was redone)
            compact_ok = permutation_check(parent, compact >= 0, compact, n_now, children) & (
                since > 2.0 * height * dt + dt
            )
            # fresh live ranks only once the compacted ones had their time (after a first go:
            # before it nobody holds a rank to compact)
            waited = since > settle + 4.0 * height * dt
            ready = kept_ok | compact_ok | (live_ok & ((went < 0) | waited))
            source_of = mux(kept_ok, _KEPT, mux(compact_ok, _COMPACT, _LIVE))
        else:
            ready = kept_ok | live_ok
            source_of = mux(kept_ok, _KEPT, _LIVE)
        freeze = ~frozen & ready & (n_now > 0)
        l_keep = mux(freeze, source_of, keep)
        l_epoch = mux(expire, epoch + 1, epoch)
        l_frozen = mux(expire, False, frozen | freeze)
        # followers hold still until every one has latched (else the first to move change
        # the tree under those still latching): "go" once the latched ranks pass the check.
        # The leader tells the last epoch that had its go (`went`) and its count, through
        # the epochs after it: a follower that hears of the go only once its epoch is over
        # (cut off meanwhile: common while a large swarm flies out) still takes its slot,
        # or it would hold still for good, and the next freeze could not keep the slots
        go = frozen & ~expire & frozen_ok
        l_went = mux(go, epoch, went)
        l_n_went = mux(go, n_fz, n_went)
        l_n = mux(freeze, n_now, n_fz)
        # a follower latches its live rank (or, keeping, its slot) on first hearing a
        # frozen epoch, and keeps it until it latches another: not hearing the leader for a
        # round (no neighbour: it hears its own export, never frozen) or a new epoch do not
        # unlatch it (re-latching a live rank of the tree as it is by then takes someone
        # else's slot), and its latch of an epoch that had its go is its slot
        source = mux(
            h_keep == _KEPT,
            o_r,
            live if compact is None else mux(h_keep == _COMPACT, compact, live),
        )
        take = follower & h_frozen & (lat_e != h_epoch) & (source >= 0)
        f_e = mux(take, h_epoch, lat_e)
        f_r = mux(take, source, lat_r)
        mine = follower & (f_e == h_went) & (h_went >= 0) & (f_r >= 0) & (f_r < h_n_went)
        # the slot a follower flies to: its latched rank once the leader says go; until the
        # next go after a new epoch, the last one (a spurious re-epoch costs nothing)
        out_r = mux(mine, f_r, mux(follower, o_r, -1))
        out_n = mux(mine, h_n_went, mux(follower, o_n, 0))
        return (
            mux(root, l_epoch, h_epoch),
            mux(root, l_frozen, False),
            mux(root, l_keep, _LIVE),
            mux(root, l_n, 0),
            mux(root, l_went, h_went),
            mux(root, l_n_went, h_n_went),
            mux(root, bad_for2, 0.0),
            mux(root, full_at2, now),
            mux(root, small_at2, now),
            mux(root, mux(expire | (opened > now), now, opened), now),
            f_e,
            f_r,
            (out_r, out_n),
        )

    init = (0, False, _LIVE, 0, -1, 0, 0.0, 0.0, 0.0, 0.0, -1, -1, (-1, 0))
    st = rep(init, step)
    rank, n = st[12]
    return rank, n


@dataclass(frozen=True)
class TreeRanked:
    """The scalable allocation: pre-order ranks along the gradient tree, frozen once formed.

    Per device O(K) work and messages (K = neighbour slots), independent of N; see
    :mod:`.ranking`. Not an id-map allocation: :func:`~.formation.formation` calls
    :meth:`ranks` instead of collecting the swarm at the leader.

    Args:
        settle: seconds the counts must say the membership changed before re-ranking.
        width: the most children a device numbers (message: 2 × width int32).
        recheck: seconds the frozen ranks may fail the permutation check before re-ranking.
        keep_order: after a membership change, compact the survivors' ranks in their order
            rather than rank the new tree afresh (see :func:`stable_ranks`): for shapes whose
            ranks lie in order along one chain of neighbours (a ring) or two (a V's or a
            line's halves); :func:`~.formation.formation` passes the shape's ``rank_order``.

    Example:
        >>> v = v_shape(mid() == 0, 30.0, np.pi / 2, 1.0, allocation=tree_ranked)
        >>> st = formation(mid() == 0, Line(20.0), 1.0, allocation=TreeRanked(settle=5.0))
    """

    settle: float = 30.0
    width: int = 32
    recheck: float = 20.0
    keep_order: bool = False
    needs_positions: ClassVar[bool] = False
    scalable: ClassVar[bool] = True

    def __post_init__(self) -> None:
        if not (self.settle >= 0 and self.recheck >= 0):
            raise ValueError(
                f"settle and recheck must be >= 0 seconds, got {self.settle}, {self.recheck}"
            )
        if not (isinstance(self.width, int) and self.width >= 1):
            raise ValueError(
                f"width must be a positive int (children per device), got {self.width!r}"
            )

    def ranks(
        self,
        potential: Field,
        leader: Field,
        follower: Field,
        metric: DistanceMetric | None,
        descent: Descent | None = None,
        order: str = "chain",
    ) -> tuple[Field, Field]:
        """``(rank, n)`` per device, ``(B, N)`` int each (see :func:`stable_ranks`; ``order``:
        the shape's ``rank_order``, which ``keep_order`` needs to be one of :data:`ORDERS`)."""
        if self.keep_order and order not in ORDERS:
            raise ValueError(
                f"TreeRanked(keep_order=True) keeps the survivors' order along a shape whose "
                f"ranks lie in one chain of neighbours or two halves {ORDERS}; this shape's "
                f"rank_order is {order!r} (a VShape with arms='alternating': use "
                "arms='halves', or keep_order=False)"
            )
        return stable_ranks(
            potential,
            leader,
            follower,
            self.settle,
            metric,
            self.width,
            self.recheck,
            descent,
            self.keep_order,
            order if self.keep_order else "chain",
        )

    def __call__(self, present: Any, positions: Any, slots: Any, xp: Any) -> Any:
        raise TypeError("tree_ranked does not rank an id map; formation() calls its ranks() method")


tree_ranked = TreeRanked()
"""The scalable allocation (:class:`TreeRanked`, default ``settle`` = 10 s)."""
