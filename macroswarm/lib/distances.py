"""Neighbour metrics: the distances gradients and collections are computed on.

A metric is a zero-argument function returning the neighbour field of distances from me to
each neighbour, ``(B, N, K)`` (ScaFi's ``metric``, Collektive's ``metric`` lambda):
``nbr_range`` (the sensed Euclidean range, m; the default everywhere) or :func:`hops`.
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
