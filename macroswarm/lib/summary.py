"""Summaries known everywhere: collect toward a sink, then spread the result back.

ScaFi ``BlocksWithGC`` names → here: ``summarize(sink, acc, local, Null)`` →
:func:`summarize`, ``average(sink, value)`` → :func:`average`. Collektive builds the same from
``convergeCast`` and ``gradientCast``.
"""

from __future__ import annotations

from ..core import Field, as_field
from ..core.types import FieldLike, Value
from .accumulation import C, Reducer
from .distances import DistanceMetric, hops
from .spreading import broadcast_along, gradient_with_descent


def summarize(
    sink: FieldLike,
    acc: str | Reducer,
    local: Value,
    null: Value = None,
    metric: DistanceMetric | None = hops,
) -> Value:
    """``C`` of ``local`` toward the nearest sink, broadcast back down the same gradient: every
    device of a sink's region gets that region's aggregate (ScaFi ``summarize``).

    Args:
        sink: boolean field ``(B, N)``, true at the collecting device(s).
        acc, local, null: as for :func:`~macroswarm.lib.C` (``"sum"``, ``"min"``, ...).
        metric: neighbour distances of the collection's gradient. The default, :func:`hops`,
            gives every device of the region a parent strictly nearer the sink, also where
            devices are co-located (on ``nbr_range``, ScaFi's default, devices at distance 0
            from one another tie and collect nothing from each other).
    Returns:
        The aggregate at every device (+ the structure of ``local``); a region without a sink
        keeps the partial aggregates of ``C``.
    """
    potential, along = gradient_with_descent(sink, metric)
    return broadcast_along(potential, C(potential, acc, local, null), metric, descent=along)


def average(sink: FieldLike, value: FieldLike, metric: DistanceMetric | None = hops) -> Field:
    """The mean of ``value`` over a sink's region, known at every device (ScaFi ``average``):
    ``summarize(sum of value) / summarize(sum of 1)``; ``(B, N)`` (or ``value``'s shape)."""
    potential, along = gradient_with_descent(sink, metric)  # one choice for both broadcasts
    total = C(potential, "sum", as_field(value) * 1.0)
    total = broadcast_along(potential, total, metric, descent=along)
    count = broadcast_along(potential, C(potential, "sum", 1.0), metric, descent=along)
    return total / count


__all__ = ["average", "summarize"]
