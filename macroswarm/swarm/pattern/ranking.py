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
ranks passes it with a chance of about 2⁻⁶⁴, whatever n.

Beside this module: :mod:`.ranking_state` (the state the freezing keeps, and its rules) and
:mod:`.ranking_order` (keeping the order after failures). The design's reasons: "Formations
at scale" in docs/blocks.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any, ClassVar, NamedTuple

import numpy as np

from ...core import (
    Field,
    NbrField,
    delta_time,
    mid,
    mux,
    nbr,
    norm,
    rep,
    share,
    timestamp,
)
from ...core.backend import computed_once, prefix_sum, take_along
from ...core.random import hash_counters, stable_hash
from ...lib import Descent, broadcast_along
from ...lib import descent as lib_descent
from ...lib.accumulation import parent_along
from ...lib.distances import DistanceMetric, hops
from ...lib.idmap import first_true
from .ranking_order import ORDERS, along_halves, compact_ranks, halves_of
from .ranking_state import (
    COMPACT,
    INITIAL,
    KEPT,
    LIVE,
    Epoch,
    Latch,
    RankingState,
    Slot,
    expiry,
    kept_at,
    latch_source,
    latched,
    next_epoch,
    next_latch,
    next_slot,
    since_opened,
)

__all__ = [
    "TreeRanked",
    "collect_sum",
    "permutation_check",
    "stable_ranks",
    "sticky_parent",
    "tree_children",
    "tree_ranked",
    "tree_ranks",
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
    # computed once into memory, not fused by XLA into each consumer (docs/blocks.md)
    has, w_before, w_ids = computed_once(
        xp, lambda _, c, s, i: _places(xp, c, s, i, width), parent.data[0, 0], child,
        child_size, nb_id.data[:, :, 1:],
    )  # fmt: skip
    root = potential == 0.0

    def step(state: tuple) -> tuple:
        offers, ids, _ = state  # neighbour fields: (B, N, K, W) each
        # my parent's message, read at its slot alone (the slot sticky_parent found it at),
        # not all K neighbours' two W-vectors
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
    # of `child`, found by counting bits, not by a (B, N, K-1, W) one-hot), K-1 where there
    # is no j-th child: each into memory once (docs/blocks.md)
    before = computed_once(
        xp, lambda _, c: prefix_sum(xp, c, axis=-1) - c, child_size[0, 0, 0], child_size
    )
    slot = computed_once(xp, lambda _, c: first_true(c, width, xp), child_size[0, 0, 0], child)
    has = slot < child.shape[2]
    at_slot = xp.minimum(slot, child.shape[2] - 1)
    w_before = xp.where(has, take_along(xp, before, at_slot, axis=2), 0)
    w_ids = xp.where(has, take_along(xp, ids, at_slot, axis=2), -1)
    return has, w_before, w_ids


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
    eager: bool = False,
    relative: Field | None = None,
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
            their order (:func:`~.ranking_order.compact_ranks`) when they pass the check, in
            place of fresh live ranks (whose pre-order follows the new tree, not the shape: on
            a formed ring they send the survivors across it). The live ranks are then taken
            only if the compacted ones have not passed within ``settle`` s plus four trips
            along the tree's height of the new epoch. For shapes whose consecutive ranks are
            neighbours once formed, in one chain or two (``order``).
        order: how the shape lays its ranks out (its ``rank_order``,
            :data:`~.ranking_order.ORDERS`): ``"chain"``, one chain of consecutive neighbours
            (a ring); ``"halves"``, two chains from the leader, the first ``ceil(n/2)`` ranks
            and the rest (a V's or a line's two arms, :class:`~.shapes.VShape`'s
            ``arms="halves"``): the survivors are compacted along one chain through the
            leader, from the first arm's tip to the second's
            (:func:`~.ranking_order.along_halves`), and the chain cut in halves again for
            their number, which the leader broadcasts (one integer more): everyone keeps its
            order along the chain, and only a few cross from one arm to the other, beside the
            leader.
        eager: with ``keep_order``, re-form after a membership change at close to the
            survivors' travel time (off by default: the reference timing). The followers
            fly to their compacted rank (for the leader's count, which it broadcasts) as soon
            as they have counted it while the new epoch is open, and to their latched rank as
            soon as they latch it (a frozen epoch of kept or compacted ranks; on fresh live
            ranks they still wait for the go, since moving changes the tree those latch from).
            The counts never drop within an epoch (``compact_ranks(monotone=True)``), so the
            moving survivors cannot make those still counting or latching take a wrong one,
            and with ``order="halves"`` each arm is counted from its tip inward (two chains,
            the second's places counted down from the leader's count), which halves the
            rounds the counting takes: the farthest survivors, at the tips, know their slot
            one trip along the tree's height after the epoch opens, rather than after the go
            (six trips). The go is still what makes a rank the follower's slot for the next
            epoch. The early flight in an open epoch happens only where the leader saw every
            follower settled when the epoch opened (``relative`` still: see below), so that
            spurious epochs while the swarm is still flying out move nobody: their counts,
            along an order the flying swarm does not have yet, are too small; and for the
            leader's count once it stayed the same a few rounds (:class:`Steady`: it jumps
            while the survivors fly). Sent beside the default's, whatever N: the settled
            followers' count (a float, summed along the tree) and, from the leader, its
            count and its steady count (two int64).
        relative: ``(B, N, 3)`` m, ``leader − me`` (the formation's estimate): a follower
            whose estimate moved less than 0.5 m a second for 3 s is settled (``eager``;
            None: never, and the followers fly early only once they latch).
    Returns:
        ``(rank, n)``: ``(B, N)`` int, my rank (−1 if none), and ``(B, N)`` int, the number
        of followers the ranks are for.

    The state each device keeps is a :class:`~.ranking_state.RankingState`; why the rules are
    as they are: "Formations at scale" in docs/blocks.md.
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
    height = _height(potential, children)
    now = timestamp()
    # two arms by halves: compacted along the chain through the leader, for the count the
    # leader has now (which it says too)
    halves = keep_order and order == "halves"
    eager = eager and keep_order
    seen: list[tuple] = []  # eager: what this round's step computed, for the aim
    if eager:  # whether every follower the leader counts is settled
        calm = mux(follower & _settled(relative), 1.0, 0.0)
        n_calm = Field(collect_sum(parent, calm, children).data.astype(np.int64))
        formed = (n_calm == n_now) & (n_now > 0)

    def check(valid: Field, rank: Field, n: Field) -> Field:
        return permutation_check(parent, valid, rank, n, children)

    def step(full: Any) -> Any:
        # eager: the state and the leader's count for an epoch opened on a settled swarm
        state, steady = full if eager else (full, None)
        # what the leader says: its state of the previous round (and its count, and the
        # steady count), along the potential
        if eager:
            heard, n_said, n_open = broadcast_along(
                potential, (state.leader, n_now, steady.n_open), metric, descent=descent
            )
            # a settled swarm's epoch is counted for the steady count once there is one
            calm = n_open > 0
            n_said = mux(calm, n_open, n_said)
        else:
            says = (state.leader, n_now) if halves else state.leader
            heard_all = broadcast_along(potential, says, metric, descent=descent)
            heard, n_said = heard_all if halves else (heard_all, None)
        frozen_ok = check(latched(follower, heard, state.latch), state.latch.rank, heard.n)
        clocks, expire = expiry(
            state.leader, state.clocks, n_now, frozen_ok, now, dt, settle, recheck, height
        )
        # a new epoch keeps the slots followers fly to when they still are a permutation for
        # the count (a spurious epoch, e.g. a subtree cut off a while): no reshuffle
        kept_ok = check(follower & (state.slot.rank >= 0), state.slot.rank, n_now)
        compact = None
        if keep_order:
            compact = _compacted(
                follower, heard, state.latch, state.slot, n_said if halves else None, eager
            )
            since = since_opened(state.clocks, now)
            # the check sums what the subtrees computed up to a height's rounds ago: it is
            # about this epoch's counts only once the epoch went down and the sums came back up
            compact_ok = check(compact >= 0, compact, n_now) & (since > 2.0 * height * dt + dt)
            # fresh live ranks only once the compacted ones had their time (after a first go:
            # before it nobody holds a rank to compact)
            waited = since > settle + 4.0 * height * dt
            ready = kept_ok | compact_ok | (live_ok & ((state.leader.went < 0) | waited))
            source = mux(kept_ok, KEPT, mux(compact_ok, COMPACT, LIVE))
        else:
            ready = kept_ok | live_ok
            source = mux(kept_ok, KEPT, LIVE)
        mine = next_epoch(state.leader, expire, ready, source, frozen_ok, n_now)
        latch = next_latch(
            follower, heard, state.latch, latch_source(heard, state.slot, live, compact)
        )
        slot = next_slot(follower, heard, latch, state.slot)
        kept = RankingState(*kept_at(root, mine, clocks, heard, now), latch, slot)
        if not eager:
            return kept
        seen.append((heard, calm, n_said, compact, latch, slot))
        return kept, _steady(root, steady, expire, formed, mine.frozen, n_now)

    if not eager:
        slot = rep(INITIAL, step).slot
        return slot.rank, slot.n
    rep((INITIAL, _STEADY), step)
    return _aim(follower, *seen[-1])


_STILL = 0.5
"""m/s: ``eager``'s settled follower moves its ``leader − me`` by less than this."""

_STEADY_ROUNDS = 5
"""``eager``: the rounds the leader's count must stay the same to be the steady count."""


class Steady(NamedTuple):
    """``eager``: the leader's steady count for an epoch opened on a settled swarm, ``(B, N)``
    each (elsewhere neutral: false and 0, so that a device that hears nobody hears none).

    Attributes:
        calm: bool, the epoch opened with every follower the leader counted settled.
        n_open: int64, the steady count (0: none yet, or not calm), broadcast: the count the
            survivors' compacted ranks and early slots are for. The leader's count jumps
            while the survivors fly (subtrees change parents), so it is taken only once it
            stayed the same :data:`_STEADY_ROUNDS` rounds, and kept until it does again at
            another value.
        run: int64, the rounds the count has stayed the same.
        n_prev: int64, the count of the previous round.
    """

    calm: Field
    n_open: Field
    run: Field
    n_prev: Field


_STEADY = Steady(calm=False, n_open=0, run=0, n_prev=0)


def _steady(
    root: Field, steady: Steady, expire: Field, formed: Field, frozen: Field, n_now: Field
) -> Steady:
    """The leader's :class:`Steady` after this round: ``calm`` set when an epoch opens
    (``expire``) on a ``formed`` swarm; the steady count taken while it is calm and the epoch
    open (not ``frozen``), dropped when the next opens."""
    calm = mux(expire, formed, steady.calm)
    run = mux(n_now == steady.n_prev, steady.run + 1, 0)
    take = calm & ~frozen & (run >= _STEADY_ROUNDS) & (n_now > 0)
    n_open = mux(expire, 0, mux(take, n_now, steady.n_open))
    return Steady(
        root & calm,
        mux(root & calm, n_open, 0),
        mux(root, run, 0),
        mux(root, n_now, 0),
    )


def _settled(relative: Field | None) -> Field:
    """``(B, N)`` bool: ``relative`` moved less than :data:`_STILL` m/s over each of the last
    3 s (None: false)."""
    if relative is None:
        return Field(mid().xp.zeros(mid().data.shape, dtype=bool))
    dt = delta_time()

    def step(state: tuple) -> tuple:
        prev, still_for = state
        still = norm(relative - prev) <= _STILL * dt
        return relative, mux(still, still_for + dt, 0.0)

    return rep((relative, 0.0), step)[1] >= 3.0


def _aim(
    follower: Field,
    heard: Epoch,
    calm: Field,
    n_said: Field,
    compact: Field,
    latch: Latch,
    slot: Slot,
) -> tuple[Field, Field]:
    """``eager``: the rank and count a follower flies to, ``(B, N)`` int each (−1 and 0 where
    none): in a frozen epoch, its latched rank if the epoch's ranks are kept or compacted
    (else its slot, holding still while others latch fresh ones); in an open epoch, its
    compacted rank for the leader's count once it has counted it, if the leader says the
    epoch opened on a settled swarm (``calm``, ``(B, N)`` bool; until then, what it flew to
    before); its slot where it has no other aim.

    A device that hears nobody hears its own state, an open epoch with its subtree's count:
    the aim it takes then is not followed, since the formation keeps the slot it last heard
    with news from the leader (:func:`~.formation.dead_reckoning`)."""
    mine = (
        (latch.epoch == heard.epoch)
        & (latch.rank >= 0)
        & (latch.rank < heard.n)
        & (heard.source != LIVE)
    )
    counted = calm & (compact >= 0) & (compact < n_said) & (slot.rank >= 0)

    def step(prev: tuple) -> tuple:
        rank, n = prev
        frozen = (mux(mine, latch.rank, slot.rank), mux(mine, heard.n, slot.n))
        open_ = (mux(counted, compact, rank), mux(counted, n_said, n))
        rank = mux(heard.frozen, frozen[0], open_[0])
        n = mux(heard.frozen, frozen[1], open_[1])
        return mux(follower, rank, -1), mux(follower, n, 0)

    rank, n = rep((-1, 0), step)
    has = rank >= 0
    return mux(has, rank, slot.rank), mux(has, n, slot.n)


def _height(potential: Field, children: NbrField) -> Field:
    """The largest ``potential`` in my subtree, ``(B, N)`` (at the root: the tree's height;
    0 where infinite). Latching and checking take a few trips along it."""
    height = share(
        potential,
        lambda v: mux(
            children.any(include_self=False),
            mux(children, v, -np.inf).max(include_self=False),
            potential,
        ),
    )
    return mux(height < np.inf, height, 0.0)


def _compacted(
    follower: Field,
    heard: Epoch,
    latch: Latch,
    slot: Slot,
    n_said: Field | None,
    eager: bool = False,
) -> Field:
    """The followers' slots compacted in their order for the heard epoch, ``(B, N)`` int
    (:func:`~.ranking_order.compact_ranks`); with ``n_said`` (the leader's count, ``(B, N)``
    int) along the chain through the leader, cut in halves again for that count
    (:func:`~.ranking_order.along_halves`).

    The counts are read while the leader's epoch is open and by followers latching them: from
    the epoch's first round at each device (its tag) until it has latched; skipped (a
    batch-wide branch) once every device of the batch has."""
    wanted = ~heard.frozen | ((heard.source == COMPACT) & (latch.epoch != heard.epoch))
    if n_said is None:
        return compact_ranks(slot.rank, follower, heard.epoch, wanted, monotone=eager)
    if not eager:
        place = compact_ranks(along_halves(slot.rank, slot.n), follower, heard.epoch, wanted)
        return halves_of(place, n_said)
    # eager: each arm from its tip inward, the second in ranks from _ARM on (its tip first):
    # the first arm's places are the counts, the second's the leader's count less one less
    # the survivors beyond me on my arm
    second = slot.rank >= (slot.n + 1) // 2
    place = along_halves(slot.rank, slot.n)
    key = mux(slot.rank >= 0, mux(second, _ARM + slot.n - 1 - place, place), -1)
    floor = mux(second, _ARM, 0)
    count = compact_ranks(key, follower, heard.epoch, wanted, floor=floor, monotone=True)
    new = mux(count >= 0, mux(second, n_said - 1 - count, count), -1)
    return halves_of(new, n_said)


_ARM = 1 << 30
"""``eager`` counting on two arms: the second arm's ranks begin here (int32 keys; a swarm
has far fewer than 2³⁰ followers)."""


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
        eager: with ``keep_order``, the survivors fly to their compacted slots as soon as
            they have counted them, each arm of a V or a line counted from its tip inward
            (see :func:`stable_ranks`): a re-formation close to the travel time. Off by
            default.

    Example:
        >>> v = v_shape(mid() == 0, 30.0, np.pi / 2, 1.0, allocation=tree_ranked)
        >>> st = formation(mid() == 0, Line(20.0), 1.0, allocation=TreeRanked(settle=5.0))
    """

    settle: float = 30.0
    width: int = 32
    recheck: float = 20.0
    keep_order: bool = False
    eager: bool = False
    needs_positions: ClassVar[bool] = False
    scalable: ClassVar[bool] = True

    def __post_init__(self) -> None:
        if not (self.settle >= 0 and self.recheck >= 0):
            raise ValueError(
                f"settle and recheck must be >= 0 seconds, got {self.settle}, {self.recheck}"
            )
        if self.eager and not self.keep_order:
            raise ValueError(
                "TreeRanked(eager=True) flies the survivors to their compacted slots early: "
                "it needs keep_order=True"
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
        relative: Field | None = None,
    ) -> tuple[Field, Field]:
        """``(rank, n)`` per device, ``(B, N)`` int each (see :func:`stable_ranks`; ``order``:
        the shape's ``rank_order``, which ``keep_order`` needs to be one of
        :data:`~.ranking_order.ORDERS`; ``relative``: ``leader − me``, for ``eager``)."""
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
            self.eager,
            relative,
        )

    def __call__(self, present: Any, positions: Any, slots: Any, xp: Any) -> Any:
        raise TypeError("tree_ranked does not rank an id map; formation() calls its ranks() method")


tree_ranked = TreeRanked()
"""The scalable allocation (:class:`TreeRanked`, default ``settle`` = 10 s)."""
