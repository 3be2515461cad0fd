"""The channel: the devices on a shortest path between two regions, with a width.

ScaFi ``channel(source, target, width)``; Collektive ``channel``. Self-stabilising (built on
gradients); repairs itself when devices move or fail.
"""

from __future__ import annotations

from ..core import Field
from ..core.types import FieldLike
from .distances import DistanceMetric
from .spreading import distance_between, gradient


def channel(
    source: FieldLike, target: FieldLike, width: float, metric: DistanceMetric | None = None
) -> Field:
    """True at the devices within ``width`` of a shortest path from the source to the target:
    ``d(source) + d(target) <= d(source, target) + width``.

    Args:
        source, target: boolean fields ``(B, N)``.
        width: metres of slack around the shortest path (>= 0).
        metric: neighbour distances (default ``nbr_range``).
    Returns:
        Boolean ``(B, N)``; false everywhere when the two regions are not connected.
    """
    w = float(width)
    if not w >= 0:
        raise ValueError(f"channel: width must be >= 0 metres, got {width}")
    ds = gradient(source, metric)
    dt = gradient(target, metric)
    between = distance_between(source, target, metric)
    return (ds + dt <= between + w) & (between < float("inf"))


__all__ = ["channel"]
