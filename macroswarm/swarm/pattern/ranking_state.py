"""The state :func:`~.ranking.stable_ranks` keeps in its ``rep``, and the rules that update it.

Per device, ``(B, N)`` fields throughout: the leader's allocation (:class:`Epoch`, what it
broadcasts) and the clocks that expire it (:class:`Clocks`), a follower's latched rank
(:class:`Latch`) and the slot it flies to (:class:`Slot`), together a :class:`RankingState`.
The functions here are the rules that read no neighbour; the aggregate half (the leader's
broadcast, the permutation checks, the compaction) is in :mod:`.ranking`.
"""

from __future__ import annotations

from typing import Any, NamedTuple, TypeVar

import numpy as np

from ...core import Field, mux

__all__ = [
    "COMPACT",
    "INITIAL",
    "KEPT",
    "LIVE",
    "Clocks",
    "Epoch",
    "Latch",
    "RankingState",
    "Slot",
    "expiry",
    "kept_at",
    "latch_source",
    "latched",
    "next_epoch",
    "next_latch",
    "next_slot",
    "since_opened",
]

LIVE, KEPT, COMPACT = np.int8(0), np.int8(1), np.int8(2)
"""Where a frozen allocation's ranks come from (:attr:`Epoch.source`, one byte in the leader's
broadcast): the tree's live ranks, the slots the followers fly to, the survivors' slots
compacted in their order (:func:`~.ranking.compact_ranks`)."""


class Epoch(NamedTuple):
    """The leader's allocation, as it keeps and broadcasts it: ``(B, N)`` each. At the leader
    its own; at every other device the epoch and the last go it heard (the rest neutral: not
    frozen, :data:`LIVE`, count 0), which it relays where it hears nobody.

    Attributes:
        epoch: int64, the allocation's number; the leader opens the next when the frozen
            ranks stop being valid.
        frozen: bool, whether the epoch's ranks are frozen.
        source: int8, where the frozen ranks come from (:data:`LIVE`, :data:`KEPT`,
            :data:`COMPACT`).
        n: int64, the number of followers the frozen ranks are for.
        went: int64, the last epoch that had its go (the leader saw every latched rank);
            −1 before the first.
        n_went: int64, the number of followers of epoch ``went``.
    """

    epoch: Field
    frozen: Field
    source: Field
    n: Field
    went: Field
    n_went: Field


class Clocks(NamedTuple):
    """The leader's clocks, ``(B, N)`` float64 s each (elsewhere 0 and the current time).

    Attributes:
        bad_for: seconds, over the rounds whose count is the frozen one, that the frozen
            ranks have failed the permutation check.
        full_at: the last time the count reached the frozen one (or nothing was frozen).
        small_at: the last time the count was at most the frozen one (or nothing was frozen).
        opened: when the current epoch opened.
    """

    bad_for: Field
    full_at: Field
    small_at: Field
    opened: Field


class Latch(NamedTuple):
    """A follower's latched rank: ``epoch``, ``(B, N)`` int64, the epoch it latched in, and
    ``rank``, ``(B, N)`` int64, the rank it latched (−1 each where none)."""

    epoch: Field
    rank: Field


class Slot(NamedTuple):
    """The slot a follower flies to: ``rank``, ``(B, N)`` int64 (−1 where none and at every
    non-follower), and ``n``, ``(B, N)`` int64, the number of followers it is a slot for (0
    where none)."""

    rank: Field
    n: Field


class RankingState(NamedTuple):
    """Everything :func:`~.ranking.stable_ranks` keeps from one round to the next."""

    leader: Epoch
    clocks: Clocks
    latch: Latch
    slot: Slot


_T = TypeVar("_T")


def _constants(kind: type[_T], **values: Any) -> _T:
    """A part of the state made of constants, which ``rep`` lifts to ``(B, N)`` fields (the
    attributes are typed as the fields its step function sees)."""
    return kind(**values)


INITIAL = RankingState(
    _constants(Epoch, epoch=0, frozen=False, source=LIVE, n=0, went=-1, n_went=0),
    _constants(Clocks, bad_for=0.0, full_at=0.0, small_at=0.0, opened=0.0),
    _constants(Latch, epoch=-1, rank=-1),
    _constants(Slot, rank=-1, n=0),
)
"""The state of a device that has just started: epoch 0 open, nothing latched, no slot."""


def latched(follower: Field, heard: Epoch, latch: Latch) -> Field:
    """``(B, N)`` bool: the followers whose latched rank is one of the heard frozen epoch's
    (what the leader checks for its go)."""
    return (
        follower
        & heard.frozen
        & (latch.epoch == heard.epoch)
        & (latch.rank >= 0)
        & (latch.rank < heard.n)
    )


def expiry(
    leader: Epoch,
    clocks: Clocks,
    n_now: Field,
    frozen_ok: Field,
    now: Field,
    dt: Field,
    settle: float,
    recheck: float,
    height: Field,
) -> tuple[Clocks, Field]:
    """The leader's clocks after this round, and whether its frozen epoch expires, ``(B, N)``
    bool.

    The counts the leader collects (``n_now``, ``(B, N)`` int64) jump while subtrees change
    parents, so the membership has changed only if no count in ``settle`` s reached (or
    stayed within) the frozen one. A frozen allocation that fails the permutation check
    (``frozen_ok``, ``(B, N)`` bool) for ``recheck`` seconds (plus four trips along the tree's
    ``height``, in rounds of ``dt`` s) of rounds whose count is right expires as well:
    collisions, corrupted state, followers that could not latch. ``now``: ``(B, N)`` s.
    """
    reset = ~leader.frozen
    told = n_now == leader.n  # the tree's count is right: the check means something
    bad_for = mux(reset | frozen_ok, 0.0, mux(told, clocks.bad_for + dt, clocks.bad_for))
    full_at = mux(reset | (n_now >= leader.n), now, clocks.full_at)
    small_at = mux(reset | (n_now <= leader.n), now, clocks.small_at)
    expire = leader.frozen & (
        (now - full_at > settle)
        | (now - small_at > settle)
        | (bad_for > recheck + 4.0 * height * dt)
    )
    # an opening time in the future is corrupted state: counted from now
    opened = mux(expire | (clocks.opened > now), now, clocks.opened)
    return Clocks(bad_for, full_at, small_at, opened), expire


def since_opened(clocks: Clocks, now: Field) -> Field:
    """Seconds since the leader's epoch opened, ``(B, N)`` (an opening time in the future is
    corrupted state: 0)."""
    return now - mux(clocks.opened > now, now, clocks.opened)


def next_epoch(
    leader: Epoch, expire: Field, ready: Field, source: Field, frozen_ok: Field, n_now: Field
) -> Epoch:
    """The leader's allocation after this round.

    An open epoch freezes when ranks from ``source`` (``(B, N)`` int8) are ``ready`` (they
    pass the check for the count ``n_now``); a frozen one that expires (``expire``) opens
    the next epoch. A frozen epoch whose latched ranks pass the check (``frozen_ok``) has its go:
    followers hold still until then, or the first to move would change the tree under those
    still latching. ``went`` and ``n_went`` carry the last go through the epochs after it,
    so that a follower cut off while it spread still takes its slot.
    """
    freeze = ~leader.frozen & ready & (n_now > 0)
    go = leader.frozen & ~expire & frozen_ok
    return Epoch(
        epoch=mux(expire, leader.epoch + 1, leader.epoch),
        frozen=mux(expire, False, leader.frozen | freeze),
        source=mux(freeze, source, leader.source),
        n=mux(freeze, n_now, leader.n),
        went=mux(go, leader.epoch, leader.went),
        n_went=mux(go, leader.n, leader.n_went),
    )


def kept_at(
    root: Field, mine: Epoch, clocks: Clocks, heard: Epoch, now: Field
) -> tuple[Epoch, Clocks]:
    """The leader's part of the state as each device keeps it: at the ``root`` (``(B, N)``
    bool, the leader) its own allocation and clocks after this round; elsewhere the epoch
    and the last go it heard, neutral values for the rest (``now``: ``(B, N)`` s)."""
    epoch = Epoch(
        epoch=mux(root, mine.epoch, heard.epoch),
        frozen=mux(root, mine.frozen, False),
        source=mux(root, mine.source, LIVE),
        n=mux(root, mine.n, 0),
        went=mux(root, mine.went, heard.went),
        n_went=mux(root, mine.n_went, heard.n_went),
    )
    kept = Clocks(
        bad_for=mux(root, clocks.bad_for, 0.0),
        full_at=mux(root, clocks.full_at, now),
        small_at=mux(root, clocks.small_at, now),
        opened=mux(root, clocks.opened, now),
    )
    return epoch, kept


def latch_source(heard: Epoch, slot: Slot, live: Field, compact: Field | None) -> Field:
    """The rank a follower latches for the heard epoch, ``(B, N)`` int: its slot's (kept), its
    compacted one, or its live rank, as the epoch's ``source`` says (``compact`` None: the
    allocation does not keep the order)."""
    fresh = live if compact is None else mux(heard.source == COMPACT, compact, live)
    return mux(heard.source == KEPT, slot.rank, fresh)


def next_latch(follower: Field, heard: Epoch, latch: Latch, source: Field) -> Latch:
    """A follower latches ``source`` (:func:`latch_source`) on first hearing a frozen epoch,
    and keeps it until it latches another: neither a round without hearing the leader (with
    no neighbour it hears its own state, never frozen) nor a new epoch unlatches it, since
    re-latching a live rank of the tree as it is by then would take someone else's slot."""
    take = follower & heard.frozen & (latch.epoch != heard.epoch) & (source >= 0)
    return Latch(mux(take, heard.epoch, latch.epoch), mux(take, source, latch.rank))


def next_slot(follower: Field, heard: Epoch, latch: Latch, slot: Slot) -> Slot:
    """The slot a follower flies to: its latched rank once it hears that the epoch it latched
    in had its go; until then its last slot (a spurious new epoch moves nobody)."""
    mine = (
        follower
        & (latch.epoch == heard.went)
        & (heard.went >= 0)
        & (latch.rank >= 0)
        & (latch.rank < heard.n_went)
    )
    return Slot(
        mux(mine, latch.rank, mux(follower, slot.rank, -1)),
        mux(mine, heard.n_went, mux(follower, slot.n, 0)),
    )
