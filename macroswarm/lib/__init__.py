"""General aggregate blocks, by intent: spreading, accumulation, election, time.

Paper / ScaFi name → Python: ``fastGradient`` → :func:`gradient`, ``classicGradient`` →
:func:`gradient_classic`, ``G`` → :func:`G`, ``G_along`` → :func:`G_along`, ``broadcast`` →
:func:`broadcast`, ``broadcastAlong`` → :func:`broadcast_along`, ``C`` → :func:`C`, ``S`` →
:func:`S`, ``countIn`` → :func:`count_in`, ``T`` → :func:`timer`, ``impulsesEvery`` →
:func:`impulses_every`; neighbour metrics: ``nbr_range`` (default) and :func:`hops`.
"""

from .accumulation import C, find_parent
from .counting import count_in
from .distances import DistanceMetric, hops
from .election import S
from .idmap import IdMap
from .spreading import (
    G,
    G_along,
    broadcast,
    broadcast_along,
    distance_between,
    gradient,
    gradient_classic,
    metric_field,
)
from .time import impulses_every, timer, timer_expired

__all__ = [
    "C",
    "DistanceMetric",
    "G",
    "G_along",
    "IdMap",
    "S",
    "broadcast",
    "broadcast_along",
    "count_in",
    "distance_between",
    "find_parent",
    "gradient",
    "gradient_classic",
    "hops",
    "metric_field",
    "impulses_every",
    "timer",
    "timer_expired",
]
