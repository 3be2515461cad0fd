"""General aggregate blocks, by intent: spreading, resilient gradients, accumulation,
summaries, channel, election, time, state and neighbourhood helpers (docs/language.md lists
each with its ScaFi and Collektive names).

Paper / ScaFi name → Python: ``fastGradient`` → :func:`gradient`, ``classicGradient`` →
:func:`gradient_classic`, ``G`` → :func:`G`, ``G_along`` → :func:`G_along`, ``broadcast`` →
:func:`broadcast`, ``broadcastAlong`` → :func:`broadcast_along`, ``C`` → :func:`C`, ``S`` →
:func:`S`, ``countIn`` → :func:`count_in`, ``T`` → :func:`timer`, ``impulsesEvery`` →
:func:`impulses_every`, ``crfGradient`` / ``bisGradient`` / ``flexGradient`` /
``svdGradient`` / ``ultGradient`` → :func:`crf_gradient` ... :func:`ult_gradient`, ``sspawn`` →
:func:`spawn`; neighbour metrics: ``nbr_range`` (default) and :func:`hops`.
"""

from .accumulation import C, C_multipath, Reducer, find_parent
from .channel import channel
from .counting import count_in
from .distances import DistanceMetric, hops
from .election import S
from .gradients import bis_gradient, crf_gradient, flex_gradient
from .gradients_stale import svd_gradient, ult_gradient
from .hood import any_hood, every_hood, merge_hood, union_hood
from .idmap import IdMap
from .processes import Process, SpawnCapacityError, Spawned, run_growing, spawn
from .spreading import (
    Descent,
    G,
    G_along,
    broadcast,
    broadcast_along,
    descent,
    distance_between,
    gradient,
    gradient_classic,
    gradient_with_descent,
    metric_field,
)
from .state import delay, goes_down, goes_up, once, round_counter, stable_for
from .summary import average, summarize
from .time import impulses_every, timer, timer_expired

__all__ = [
    "C",
    "C_multipath",
    "Descent",
    "DistanceMetric",
    "G",
    "G_along",
    "IdMap",
    "Process",
    "Reducer",
    "S",
    "SpawnCapacityError",
    "Spawned",
    "any_hood",
    "average",
    "bis_gradient",
    "broadcast",
    "broadcast_along",
    "descent",
    "channel",
    "count_in",
    "crf_gradient",
    "delay",
    "distance_between",
    "every_hood",
    "find_parent",
    "flex_gradient",
    "goes_down",
    "goes_up",
    "gradient",
    "gradient_classic",
    "gradient_with_descent",
    "hops",
    "impulses_every",
    "merge_hood",
    "metric_field",
    "once",
    "round_counter",
    "run_growing",
    "spawn",
    "stable_for",
    "summarize",
    "svd_gradient",
    "timer",
    "timer_expired",
    "ult_gradient",
    "union_hood",
]
