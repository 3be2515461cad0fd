"""Flocking blocks (MacroSwarm ``FlockLib``): Vicsek, Cucker–Smale, Reynolds and its rules.

Flocking rules are iterated maps: the velocity of the next round depends on this one. So
every block takes the *previous* velocity field and returns the next; run it in a ``rep``::

    v = rep(brownian(), lambda v: normalize(vicsek(v, OneHopNeighbourhood())))

The neighbours a block sees are chosen by a query (:mod:`.neighbourhood`, re-exported here).
Each block returns a vector field ``(B, N, 3)`` (a velocity in m/s, or for ``separation``,
``alignment``, ``cohesion`` a steering correction in m/s to add to one).

Paper / ScaFi name → Python: ``vicsek`` → :func:`vicsek`, ``cuckerSmale`` →
:func:`cucker_smale`, ``reynold`` / Reynolds → :func:`reynolds`, ``separation`` →
:func:`separation`, ``align`` → :func:`alignment` (``align`` is the core construct),
``cohesion`` → :func:`cohesion`.
"""

from __future__ import annotations

from typing import Any

from ..core import Field, NbrField, mux, nbr, nbr_range, nbr_vector, normalize
from ..core.vector import ZERO
from .movement import brownian
from .neighbourhood import (
    NeighbourhoodQuery,
    OneHopNeighbourhood,
    OneHopNeighbourhoodNearestN,
    OneHopNeighbourhoodWithinRange,
)


def _query(query: NeighbourhoodQuery | None) -> NeighbourhoodQuery:
    return OneHopNeighbourhood() if query is None else query


def _field(v: Any) -> Field:
    if isinstance(v, NbrField):
        raise TypeError("flocking blocks take the previous velocity as a local field, not nbr(v)")
    return v


def vicsek(
    velocity: Any,
    query: NeighbourhoodQuery | None = None,
    alpha: float = 0.1,
    epsilon: float = 0.1,
) -> Any:
    """The Vicsek model step (MacroSwarm ``vicsek``, Vicsek et al. 1995).

    ``v·(1 − alpha) + mean(v_j)·alpha + brownian(epsilon)``, the mean taken over the
    neighbours the query sees *and the device itself*.

    Args:
        velocity: the previous velocity field ``(B, N, 3)``, m/s.
        query: whose velocities count (default :class:`OneHopNeighbourhood`).
        alpha: weight of the neighbours' mean (0..1): the turning rate per round.
        epsilon: noise: length of a random xy vector added every round, m/s.
    Returns:
        The next velocity field ``(B, N, 3)``, m/s. For the classic constant-speed model,
        normalise it (``normalize(vicsek(v, q)) * speed``).

    Example:
        >>> q = OneHopNeighbourhoodWithinRange(50.0)
        >>> v = rep(brownian(), lambda v: normalize(vicsek(v, q)))
    """
    v = _field(velocity)
    seen = _query(query).select(nbr(v))
    mean = seen.mean(include_self=True)
    return v * (1.0 - alpha) + mean * alpha + brownian(epsilon)


def cucker_smale(
    velocity: Any,
    query: NeighbourhoodQuery | None = None,
    strength: float = 1.0,
    epsilon: float = 0.1,
) -> Any:
    """The Cucker–Smale model step (MacroSwarm ``cuckerSmale``, Cucker & Smale 2007).

    ``v + brownian(epsilon) + Σ_j (v_j − v) · strength / distance_j`` over the neighbours the
    query sees (self excluded); with no neighbours, ``v`` plus the noise. Neighbours at
    distance 0 (co-located) are skipped rather than divided by zero.

    Args:
        velocity: the previous velocity field ``(B, N, 3)``, m/s.
        query: whose velocities count (default :class:`OneHopNeighbourhood`).
        strength: coupling, metres: a neighbour at distance ``d`` pulls with weight
            ``strength / d`` per round. Keep ``Σ_j strength / d_j`` below 1 for a stable
            update (e.g. ``strength`` well under the typical distance / number of neighbours).
        epsilon: noise, length of a random xy vector added every round, m/s.
    Returns:
        The next velocity field ``(B, N, 3)``, m/s.

    Example:
        >>> q = OneHopNeighbourhoodWithinRange(50.0)
        >>> v = rep(brownian(), lambda v: normalize(cucker_smale(v, q, strength=0.5)))
    """
    v = _field(velocity)
    seen_v, dist = _query(query).select((nbr(v), nbr_range()))
    xp = v.xp
    w = dist.map(lambda d: xp.where(d > 0.0, strength / xp.where(d > 0.0, d, 1.0), 0.0))
    pull = ((seen_v - v) * w.map(lambda a: a[..., None])).sum(include_self=False)
    return v + brownian(epsilon) + pull


def separation(
    velocity: Any, query: NeighbourhoodQuery | None = None, *, weighting: str = "reference"
) -> Any:
    """Steer away from crowding neighbours (MacroSwarm / Reynolds ``separation``).

    The vectors from each neighbour the query sees to the device (``−nbr_vector``), averaged
    (self excluded); the result is ``normalize(mean) − velocity``, and zero when no neighbour
    is seen. With a :class:`OneHopNeighbourhoodWithinRange` of ``k`` metres, devices move
    apart until nobody is closer than ``k``.

    ``weighting="reference"`` (the default) averages the raw vectors, as the reference does:
    a neighbour pushes *more the farther it is*, so a very near one is drowned by the others
    and devices in a crowd can end up on top of each other (measured: with
    ``normalize(0.05·sink_at + separation)`` on a 7×7 swarm and ``k = 20`` m, 5 % of the
    nearest-neighbour distances stay under 1 m). ``weighting="inverse_distance"`` weights
    each unit vector by ``1/d`` (Reynolds' original rule): the nearest pushes hardest and the
    nearest-neighbour distances settle at ``k`` (19.2 ± 0.7 m for ``k = 20``).

    Args:
        velocity: the previous velocity field ``(B, N, 3)``, m/s.
        query: the neighbours to keep away from (typically
            ``OneHopNeighbourhoodWithinRange(k)``).
        weighting: ``"reference"`` (mean of the raw vectors) or ``"inverse_distance"``
            (mean of unit vectors weighted by 1/distance).
    Returns:
        Steering field ``(B, N, 3)``, m/s (normalise the composed velocity).

    Example:
        >>> near = OneHopNeighbourhoodWithinRange(30.0)
        >>> v = rep(ZERO, lambda v: normalize(go_to(goal) + separation(v, near)))
    """
    v = _field(velocity)
    away = _query(query).select(-nbr_vector())
    n = away.count(include_self=False)
    if weighting == "inverse_distance":
        xp = away.xp
        d2 = (away * away).map(lambda a: a.sum(axis=-1, keepdims=True))
        away = away * d2.map(lambda a: xp.where(a > 0.0, 1.0 / xp.where(a > 0.0, a, 1.0), 0.0))
    elif weighting != "reference":
        raise ValueError(
            f"separation: weighting must be 'reference' or 'inverse_distance', got {weighting!r}"
        )
    return mux(n > 0, normalize(away.mean(include_self=False)) - v, ZERO)


def alignment(velocity: Any, query: NeighbourhoodQuery | None = None) -> Any:
    """Steer toward the neighbours' heading (Reynolds' *align*; MacroSwarm ``align``).

    Named ``alignment`` here because ``align`` is the core construct. Returns
    ``normalize(mean neighbour velocity) − velocity`` (self excluded), zero with no neighbours.

    Args:
        velocity: the previous velocity field ``(B, N, 3)``, m/s.
        query: whose velocities count (default :class:`OneHopNeighbourhood`).
    Returns:
        Steering field ``(B, N, 3)``, m/s.

    Example:
        >>> q = OneHopNeighbourhoodWithinRange(60.0)
        >>> v = rep(brownian(), lambda v: normalize(v + alignment(v, q)))
    """
    v = _field(velocity)
    seen = _query(query).select(nbr(v))
    n = seen.count(include_self=False)
    return mux(n > 0, normalize(seen.mean(include_self=False)) - v, ZERO)


def cohesion(velocity: Any, query: NeighbourhoodQuery | None = None) -> Any:
    """Steer toward the neighbours' centre (Reynolds / MacroSwarm ``cohesion``).

    ``normalize(mean nbr_vector) − velocity`` (self excluded), zero with no neighbours.

    Args:
        velocity: the previous velocity field ``(B, N, 3)``, m/s.
        query: whose positions count (default :class:`OneHopNeighbourhood`).
    Returns:
        Steering field ``(B, N, 3)``, m/s.

    Example:
        >>> q = OneHopNeighbourhoodWithinRange(60.0)
        >>> v = rep(brownian(), lambda v: normalize(v + cohesion(v, q)))
    """
    v = _field(velocity)
    to = _query(query).select(nbr_vector())
    n = to.count(include_self=False)
    return mux(n > 0, normalize(to.mean(include_self=False)) - v, ZERO)


def reynolds(
    velocity: Any,
    vision_query: NeighbourhoodQuery | None = None,
    separation_query: NeighbourhoodQuery | None = None,
    separation_weight: float = 1.0,
    alignment_weight: float = 1.0,
    cohesion_weight: float = 1.0,
    *,
    separation_weighting: str = "reference",
) -> Any:
    """Reynolds' boids (MacroSwarm ``reynold``; Reynolds 1987).

    ``v + w_sep·normalize(separation(v, separation_query)) + w_align·normalize(alignment(v,
    vision_query)) + w_coh·normalize(cohesion(v, vision_query))``.

    Args:
        velocity: the previous velocity field ``(B, N, 3)``, m/s.
        vision_query: the neighbours to align with and cohere to (default
            :class:`OneHopNeighbourhood`).
        separation_query: the neighbours to keep away from (default: ``vision_query``);
            usually ``OneHopNeighbourhoodWithinRange(separation range)``.
        separation_weight, alignment_weight, cohesion_weight: weights of the three rules
            (dimensionless; each rule contributes a unit vector).
        separation_weighting: passed to :func:`separation` as ``weighting``.
    Returns:
        The next velocity field ``(B, N, 3)``, m/s (normalise it for constant speed).

    Example:
        >>> vis, sep = OneHopNeighbourhoodWithinRange(80.0), OneHopNeighbourhoodWithinRange(20.0)
        >>> v = rep(brownian(), lambda v: normalize(reynolds(v, vis, sep, 2.0, 1.0, 0.5)))
    """
    v = _field(velocity)
    vis = _query(vision_query)
    sq = vis if separation_query is None else separation_query
    return (
        v
        + normalize(separation(v, sq, weighting=separation_weighting)) * separation_weight
        + normalize(alignment(v, vis)) * alignment_weight
        + normalize(cohesion(v, vis)) * cohesion_weight
    )


__all__ = [
    "NeighbourhoodQuery",
    "OneHopNeighbourhood",
    "OneHopNeighbourhoodNearestN",
    "OneHopNeighbourhoodWithinRange",
    "alignment",
    "cohesion",
    "cucker_smale",
    "reynolds",
    "separation",
    "vicsek",
]
