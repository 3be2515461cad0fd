"""General aggregate blocks, by intent: spreading, accumulation, election, time.

Paper / ScaFi name → Python: ``fastGradient`` → :func:`gradient`, ``classicGradient`` →
:func:`gradient_classic`, ``G`` → :func:`G`, ``G_along`` → :func:`G_along`, ``broadcast`` →
:func:`broadcast`, ``broadcastAlong`` → :func:`broadcast_along`, ``C`` → :func:`C`, ``S`` →
:func:`S`, ``countIn`` → :func:`count_in`, ``T`` → :func:`timer`, ``impulsesEvery`` →
:func:`impulses_every`.
"""

from .accumulation import C, find_parent
from .counting import count_in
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
)
from .time import impulses_every, timer, timer_expired

__all__ = [
    "C",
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
    "impulses_every",
    "timer",
    "timer_expired",
]
