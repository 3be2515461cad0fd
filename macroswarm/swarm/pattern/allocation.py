"""Slot allocation: which follower takes which slot of a shape.

An allocation is a small object (:class:`Allocation`): called with the followers a device
knows (by id), and — when its :attr:`~Allocation.needs_positions` is true — their positions
relative to the leader and the slots, it returns each follower id's *rank* (the slot index the
shape is asked for). :data:`id_based` is the reference's (id order); :data:`distance_based` a
nearest-first greedy one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

__all__ = ["Allocation", "DistanceBased", "IdBased", "distance_based", "id_based"]


@runtime_checkable
class Allocation(Protocol):
    """A slot allocation strategy.

    Attributes:
        needs_positions: whether the allocation reads the followers' positions (then the leader
            collects them and allocates, once per membership change, and broadcasts the ranks);
            if false it needs only who the followers are, and every device ranks the membership
            it hears (less to send).
    """

    needs_positions: bool

    def __call__(self, present: Any, positions: Any, slots: Any, xp: Any) -> Any:
        """Ranks ``(B, N, M)`` int (−1 where absent) of the follower ids.

        Args:
            present: ``(B, N, M)`` bool, the followers (by id) a device knows.
            positions: ``(B, N, M, 3)`` each follower's position relative to the leader, metres
                (None when :attr:`needs_positions` is false).
            slots: ``(B, N, M, 3)`` the slot offsets of ranks ``0..M-1`` (None likewise).
            xp: array namespace.
        """
        ...


@dataclass(frozen=True)
class IdBased:
    """Allocate slots by id order, as the reference does: the follower with the i-th smallest
    id takes rank i.

    Example:
        >>> id_based(np.array([[[True, False, True]]]), None, None, np)   # [[[0, -1, 1]]]
        >>> v = v_shape(mid() == 0, 30.0, np.pi / 2, 1.0, allocation=id_based)
    """

    needs_positions: ClassVar[bool] = False

    def __call__(self, present: Any, positions: Any, slots: Any, xp: Any) -> Any:
        """Ranks ``(B, N, M)`` by id order; ``positions`` and ``slots`` are ignored."""
        rank = xp.cumsum(present.astype(np.int64), axis=-1) - 1
        return xp.where(present, rank, -1)


@dataclass(frozen=True)
class DistanceBased:
    """Nearest-first greedy allocation: followers, nearest to the leader first, each take the
    nearest free slot.

    Once the shape is formed it is a fixed point (every follower's nearest free slot is its
    own). The formation re-allocates only when the membership changes, from the positions of
    that moment. Cost O(M²) per device per round (M = number of ids): for small swarms.

    Example:
        >>> v = v_shape(mid() == 0, 30.0, np.pi / 2, 1.0, allocation=distance_based)
        >>> st = formation(mid() == 0, Circle(50.0), 1.0, allocation=distance_based)
    """

    needs_positions: ClassVar[bool] = True

    def __call__(self, present: Any, positions: Any, slots: Any, xp: Any) -> Any:
        """Ranks ``(B, N, M)``: see :meth:`Allocation.__call__` for the arguments."""
        m = present.shape[-1]
        n = present.sum(axis=-1)  # (B, N)
        ids = xp.arange(m)
        dist = xp.where(present, xp.sqrt((positions * positions).sum(axis=-1)), np.inf)
        order = xp.argsort(dist, axis=-1)  # nearest first; absent ids (inf) last
        free = ids < n[..., None]  # (B, N, M) slots still to give
        rank = xp.full(present.shape, -1, dtype=np.int64)

        def turn(j: Any, carry: tuple[Any, Any]) -> tuple[Any, Any]:
            rank, free = carry
            f = order[..., j]  # (B, N) the follower whose turn it is
            active = j < n
            p = xp.take_along_axis(positions, f[..., None, None], axis=2)[:, :, 0]  # (B, N, 3)
            d = slots - p[:, :, None, :]
            d = xp.where(free, (d * d).sum(axis=-1), np.inf)
            s = xp.argmin(d, axis=-1)  # (B, N)
            rank = xp.where((ids == f[..., None]) & active[..., None], s[..., None], rank)
            free = free & ~((ids == s[..., None]) & active[..., None])
            return rank, free

        if xp is np:
            carry = (rank, free)
            for j in range(m):  # M turns of whole-array steps (no loop over devices)
                carry = turn(j, carry)
            return carry[0]
        import jax

        return jax.lax.fori_loop(0, m, turn, (rank, free))[0]


id_based = IdBased()
"""The reference's allocation: ranks in id order (:class:`IdBased`)."""

distance_based = DistanceBased()
"""Nearest-first greedy allocation (:class:`DistanceBased`)."""
