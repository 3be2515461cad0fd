"""Neighbour metrics: the distances gradients and collections are computed on.

A metric is a zero-argument function returning the neighbour field of distances from me to
each neighbour, ``(B, N, K)`` (ScaFi's ``metric``, Collektive's ``metric`` lambda):
``nbr_range`` (the sensed Euclidean range, m; the default everywhere), :func:`hops` or
:func:`floored_range`.
"""

from __future__ import annotations

from collections.abc import Callable

from ..core import NbrField, nbr_range

DistanceMetric = Callable[[], NbrField]
"""A neighbour metric: ``() -> NbrField`` of distances ``(B, N, K)``."""


def hops() -> NbrField:
    """The hop metric: 1 to every neighbour (a gradient on it counts hops).

    Example:
        >>> hop_count = gradient(mid() == 0, hops)
    """
    d = nbr_range()
    return d.map(lambda a: d.xp.ones_like(a))


RANGE_FLOOR = 1e-6
"""Metres: the smallest neighbour distance :func:`floored_range` reports (a micrometre)."""


def floored_range() -> NbrField:
    """``nbr_range`` floored at :data:`RANGE_FLOOR` (a micrometre), metres ``(B, N, K)``.

    On ``nbr_range`` a device exactly on top of a source (distance 0) gets potential 0 and is
    taken for a second root by ``broadcast_along`` and ``C``; with the floor only the sources
    have potential 0, and distances above a micrometre are unchanged.

    Example:
        >>> team_leader = broadcast_along(gradient(leader, floored_range), mid(), floored_range)
    """
    d = nbr_range()
    return d.map(lambda a: d.xp.maximum(a, RANGE_FLOOR))
