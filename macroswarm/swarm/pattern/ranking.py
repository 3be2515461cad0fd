"""Scalable slot allocation: ranks from subtree sizes along the gradient tree (O(K) per device).

:data:`id_based` and :data:`distance_based` ship an id-indexed map of the whole swarm in every
message (O(N) per device, O(K·N) work per round). :data:`tree_ranked` does not know the swarm:

1. **Live ranks** (:func:`tree_ranks`): every device's parent is its lowest-potential
   neighbour (as in ``C``); ``C(sum)`` gives each device the number of followers in its
   subtree. A device whose own rank is ``s`` (the leader: none) numbers its subtree
   ``s, s+1, ...``: itself first, then its children's ranges one after the other in id order.
   Each device exports, per neighbour slot, the id there and the start of that child's range
   (two ``K``-vectors), and reads its own start in its parent's: a depth-first (pre-order)
   numbering, distinct and exactly ``0 .. n−1`` once the tree is stable.
2. **Freezing** (:func:`stable_ranks`): live ranks change whenever a subtree moves to another
   parent, which happens all the time in a moving swarm. The leader *freezes* an allocation
   once the live ranks it collects are a permutation of ``0 .. n−1`` (it checks ``C(sum)`` of
   ``1, r, r², r³`` against the closed forms), broadcasting an epoch; every follower latches
   its live rank when it first hears the epoch frozen, and keeps it. The leader keeps checking
   the latched ranks the same way; when they stop being a permutation of ``0 .. n−1`` (a
   membership change, a collision from latching while the tree changed, a corrupted state)
   for ``settle`` seconds, it opens a new epoch and the followers track the live ranks again
   until the next freeze. Hysteresis by time: a subtree missing for a few rounds does not
   re-rank anybody.

Everything sent is O(K): two ``K``-vectors of ints and a dozen scalars per device, whatever
N is. Self-stabilising: from any state the gradient settles in D rounds (D = hop diameter), the
sizes and live ranks in about 2·D more, and a bad frozen allocation is dropped ``settle``
seconds after the checks see it.

The power-sum check is a fingerprint: a single collision can never pass it (``2a = b + c`` and
``2a² = b² + c²`` force ``a = b = c``); several collisions that exactly compensate four power
sums can, in principle.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ...core import Field, mid, mux, nbr, rep, share, timestamp
from ...lib import C, broadcast_along
from ...lib.accumulation import find_parent
from ...lib.distances import DistanceMetric, hops

__all__ = ["TreeRanked", "permutation_check", "stable_ranks", "tree_ranked", "tree_ranks"]


def tree_ranks(potential: Field, follower: Field) -> tuple[Field, Field]:
    """Live pre-order ranks along the tree of ``potential`` (no freezing).

    Args:
        potential: ``(B, N)`` the formation's potential (0 at the leader).
        follower: ``(B, N)`` bool, the devices that take a slot.
    Returns:
        ``(rank, size)``: ``(B, N)`` int, my rank (−1 where unknown or not a follower), and
        ``(B, N)`` float, the number of followers in my subtree (at the leader: all it reaches).
    """
    xp = follower.xp
    me = mid()
    parent = find_parent(potential)
    size = C(potential, "sum", mux(follower, 1.0, 0.0))
    nb_parent, nb_size, nb_id = nbr((parent, size, me))
    child = (nb_parent == me).data[:, :, 1:] & nb_parent.mask[:, :, 1:]  # (B, N, K-1)
    child_size = xp.where(child, nb_size.data[:, :, 1:], 0.0).astype(np.int64)
    before = xp.cumsum(child_size, axis=-1) - child_size  # neighbour slots are in id order
    slot_ids = xp.where(child, nb_id.data[:, :, 1:], -1)
    root = potential == 0.0
    k1 = slot_ids.shape[-1]

    def step(state: tuple) -> tuple:
        offers, ids, _ = state  # neighbour fields: (B, N, K, K-1) each
        key = mux(nb_id == parent, 0, 1)  # 0 at my parent's slot
        p_offers, p_ids = key.min_select((offers, ids), include_self=False, default=-1)
        match = (p_ids.data == me.data[..., None]) & (p_offers.data >= 0)
        found = match.any(axis=-1) & (parent.data >= 0)
        start = xp.where(match, p_offers.data, 0).sum(axis=-1)
        rank = xp.where(found & follower.data & ~root.data, start, -1)
        base = xp.where(root.data, 0, rank + 1)  # where my children's ranges begin
        ok = (root.data | (rank >= 0))[..., None] & child
        new_offers = xp.where(ok, base[..., None] + before, -1)
        return Field(new_offers), Field(xp.where(ok, slot_ids, -1)), Field(rank)

    minus = Field(xp.full(follower.data.shape + (k1,), -1, dtype=np.int64))
    _, _, rank = share((minus, minus, -1), step)
    return rank, size


def _power_sums(n: Any, xp: Any) -> tuple[Any, Any, Any]:
    s1 = n * (n - 1) / 2.0
    return s1, (n - 1) * n * (2 * n - 1) / 6.0, s1 * s1


def permutation_check(potential: Field, valid: Field, rank: Field, n: Field) -> Field:
    """At the root: whether the valid ranks it collects are exactly ``0 .. n−1``, ``(B, N)``.

    ``C(sum)`` of ``(1, r, r², r³)`` over the devices with ``valid`` compared with their
    closed forms for ``n`` (exact in float64 up to n ≈ 70 000).
    """
    xp = rank.xp
    r = xp.where(valid.data, rank.data * 1.0, 0.0)
    one = xp.where(valid.data, 1.0, 0.0)
    got = C(potential, "sum", Field(xp.stack([one, r, r * r, r * r * r], axis=-1))).data
    nf = n.data * 1.0
    e1, e2, e3 = _power_sums(nf, xp)
    ok = (got[..., 0] == nf) & (got[..., 1] == e1) & (got[..., 2] == e2) & (got[..., 3] == e3)
    return Field(ok)


def stable_ranks(
    potential: Field,
    leader: Field,
    follower: Field,
    settle: float = 10.0,
    metric: DistanceMetric | None = hops,
) -> tuple[Field, Field]:
    """Ranks that are frozen once formed and re-allocated only when they stop being valid.

    Args:
        potential: ``(B, N)`` the formation's potential. leader: ``(B, N)`` bool.
        follower: ``(B, N)`` bool, the devices that take a slot.
        settle: seconds the frozen ranks must fail the leader's check before a new epoch.
        metric: the potential's metric (for the broadcast).
    Returns:
        ``(rank, n)``: ``(B, N)`` int, my rank (−1 if none), and ``(B, N)`` int, the number
        of followers the ranks are for.
    """
    live, size = tree_ranks(potential, follower)
    root = leader & (potential == 0.0)
    n_now = Field(size.data.astype(np.int64))
    live_ok = permutation_check(potential, live >= 0, live, n_now)
    now = timestamp()

    def step(state: tuple) -> tuple:
        epoch, frozen, n_fz, good_at, lat_e, lat_r, _ = state
        # what the leader says (its state of the previous round), along the potential
        h_epoch, h_frozen, h_n, h_live_n = broadcast_along(
            potential, (epoch, frozen, n_fz, n_now), metric
        )
        latched = follower & h_frozen & (lat_e == h_epoch) & (lat_r >= 0) & (lat_r < h_n)
        frozen_ok = permutation_check(potential, latched, lat_r, h_n)
        # the leader's step
        still = frozen & frozen_ok & (n_now == n_fz)
        good_at2 = mux(still | ~frozen, now, good_at)
        expire = frozen & (now - good_at2 > settle)
        freeze = ~frozen & live_ok & (n_now > 0)
        l_epoch = mux(expire, epoch + 1, epoch)
        l_frozen = mux(expire, False, frozen | freeze)
        l_n = mux(freeze, n_now, n_fz)
        # a follower latches its live rank on first hearing a frozen epoch
        take = follower & h_frozen & (lat_e != h_epoch) & (live >= 0)
        f_e = mux(take, h_epoch, mux(h_frozen, lat_e, -1))
        f_r = mux(take, live, mux(h_frozen, lat_r, -1))
        mine = follower & h_frozen & (f_e == h_epoch) & (f_r >= 0) & (f_r < h_n)
        return (
            mux(root, l_epoch, h_epoch),
            mux(root, l_frozen, False),
            mux(root, l_n, 0),
            mux(root, good_at2, now),
            f_e,
            f_r,
            (mine, h_frozen, h_n, h_live_n),
        )

    init = (0, False, 0, 0.0, -1, -1, (False, False, 0, 0))
    st = rep(init, step)
    latched, h_frozen, h_n, h_live_n = st[6]
    rank = mux(latched, st[5], mux(h_frozen, -1, live))
    n = mux(latched, h_n, h_live_n)
    return mux(follower, rank, -1), n


@dataclass(frozen=True)
class TreeRanked:
    """The scalable allocation: pre-order ranks along the gradient tree, frozen once formed.

    Per device O(K) work and messages (K = neighbour slots), independent of N; see
    :mod:`.ranking`. Not an id-map allocation: :func:`~.formation.formation` calls
    :meth:`ranks` instead of collecting the swarm at the leader.

    Args:
        settle: seconds the frozen ranks must fail the leader's check before re-ranking.

    Example:
        >>> v = v_shape(mid() == 0, 30.0, np.pi / 2, 1.0, allocation=tree_ranked)
        >>> st = formation(mid() == 0, Line(20.0), 1.0, allocation=TreeRanked(settle=5.0))
    """

    settle: float = 10.0
    needs_positions: ClassVar[bool] = False
    scalable: ClassVar[bool] = True

    def __post_init__(self) -> None:
        if not self.settle >= 0:
            raise ValueError(f"settle must be >= 0 seconds, got {self.settle}")

    def ranks(
        self, potential: Field, leader: Field, follower: Field, metric: DistanceMetric | None
    ) -> tuple[Field, Field]:
        """``(rank, n)`` per device, ``(B, N)`` int each (see :func:`stable_ranks`)."""
        return stable_ranks(potential, leader, follower, self.settle, metric)

    def __call__(self, present: Any, positions: Any, slots: Any, xp: Any) -> Any:
        raise TypeError("tree_ranked does not rank an id map; formation() calls its ranks() method")


tree_ranked = TreeRanked()
"""The scalable allocation (:class:`TreeRanked`, default ``settle`` = 10 s)."""
