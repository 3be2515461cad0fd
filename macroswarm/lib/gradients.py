"""Self-healing gradients that rise fast when a source disappears: CRF, BIS and Flex.

The share-based :func:`~macroswarm.lib.gradient` converges fast while distances fall, but when
a source vanishes the remaining devices "count to infinity": each round a value can rise by at
most the shortest edge around it, so co-located devices (edges of length 0) never rise. The
blocks here bound that:

* :func:`crf_gradient` — constraint and restoring force (Beal et al., 2008; ScaFi
  ``crfGradient``, Collektive ``crfGradient``): a device no neighbour constrains rises at
  ``raising_speed`` m/s.
* :func:`bis_gradient` — bounded information speed (Audrito et al., 2017; ScaFi
  ``bisGradient``, Collektive ``bisGradient``): each value carries the time its information
  travelled; information older than ``t`` can be no nearer than ``speed * t - radius``.
* :func:`flex_gradient` — Flex (Beal, 2009; ScaFi ``flexGradient``): changes a value only when
  its steepest slope to a neighbour leaves ``[1 - epsilon, 1 + epsilon]`` (bounded distortion,
  fewer updates under metric noise), and snaps down to a much smaller constraint at once. The
  slope is taken over the neighbours only (ScaFi's includes the device's own slope 0, which
  keeps a local minimum from ever rising after its source disappears).

All distances in metres, times in seconds (``delta_time``, ``timestamp``), ``(B, N)`` floats.
"""

from __future__ import annotations

import numpy as np

from ..core import Field, delta_time, mux, nbr, rep, share, timestamp
from ..core.types import FieldLike
from .distances import DistanceMetric
from .spreading import metric_field


def crf_gradient(
    source: FieldLike, raising_speed: float = 5.0, metric: DistanceMetric | None = None
) -> Field:
    """Distance to the nearest source with a restoring force (CRF; ScaFi ``crfGradient``).

    State ``(g, speed, hops)``. Sources hold ``(0, 0, 0)``. A neighbour *constrains* me when
    ``g_nbr + d + speed * lag <= g`` (``lag``: its round interval plus mine) and it either
    offers a strictly smaller value or is fewer hops from the source (so that co-located
    devices, at distance 0, cannot hold each other up after their source disappears — ScaFi's
    version stays stuck there); if one does, ``g = min(g_nbr + d)`` over the constraining
    neighbours, ``speed = 0`` and ``hops`` = that neighbour's + 1; if none does, the value
    rises: ``g += raising_speed * delta_time`` and ``speed = raising_speed``.

    Args:
        source: boolean field ``(B, N)``.
        raising_speed: m/s at which unsupported values rise (> 0).
        metric: neighbour distances (default ``nbr_range``).
    Returns:
        ``(B, N)`` distances; +inf before any source is reachable.
    """
    v = float(raising_speed)
    if not v > 0:
        raise ValueError(f"crf_gradient: raising_speed must be > 0 m/s, got {raising_speed}")
    m = metric_field(metric)
    dt = delta_time()
    lag = nbr(dt) + dt

    def step(state: tuple) -> tuple:
        g_n, speed_n, h_n = state
        g, speed, h = g_n.local, speed_n.local, h_n.local
        through = g_n + m
        # a neighbour supports me if it is lower by more than it can rise meanwhile and, when
        # it offers no strict improvement, sits nearer the source in hops: co-located devices
        # (edges of length 0) cannot hold each other up once their source is gone
        constrains = (through + lag * speed <= g) & ((through < g) | (h_n < h))
        key = mux(constrains, through, np.inf)
        best, best_h = key.min_select((key, h_n), include_self=False)
        supported = constrains.any(include_self=False)
        new = mux(supported, (best, 0.0, best_h + 1.0), (g + v * dt, v, np.inf))
        return mux(source, (0.0, 0.0, 0.0), new)

    return share((np.inf, 0.0, np.inf), step)[0]


def bis_gradient(
    source: FieldLike, speed: float, radius: float, metric: DistanceMetric | None = None
) -> Field:
    """Distance to the nearest source with bounded information speed (ScaFi ``bisGradient``).

    State ``(g, t)``: the estimate and the age in seconds of the information it rests on.
    Sources hold ``(0, 0)``; elsewhere the lexicographic minimum over the neighbours (self
    excluded) of ``(max(g_nbr + d, speed * t_nbr - radius), t_nbr + lag)``, ``lag`` the time
    since the neighbour computed its value. Information that is ``t`` old cannot come from
    nearer than ``speed * t - radius``, so after a source disappears every value rises at
    ``speed`` m/s at least, even between co-located devices.

    Args:
        source: boolean field ``(B, N)``.
        speed: the slowest speed (m/s) at which information travels in the network; the
            estimate is exact where information is never slower (e.g. shortest edge / round).
        radius: the communication radius in metres (the slack of the bound).
        metric: neighbour distances (default ``nbr_range``).
    Returns:
        ``(B, N)`` distances; +inf where no source was ever reachable.
    """
    s, r = float(speed), float(radius)
    if not s > 0 or not r >= 0:
        raise ValueError(f"bis_gradient: need speed > 0 and radius >= 0, got {speed}, {radius}")
    m = metric_field(metric)
    now = timestamp()
    lag = now - nbr(now)

    def step(state: tuple) -> tuple:
        g_n, t_n = state
        through, bound = g_n + m, t_n * s - r
        est = mux(through >= bound, through, bound)
        age = t_n + lag
        best_g = est.min(include_self=False)
        tie = est == best_g
        best_t = mux(tie, age, np.inf).min(include_self=False)
        return mux(source, (0.0, 0.0), (best_g, best_t))

    return share((np.inf, np.inf), step)[0]


def flex_gradient(
    source: FieldLike,
    epsilon: float = 0.5,
    radius: float = 1.0,
    delta: float = 1.0,
    metric: DistanceMetric | None = None,
) -> Field:
    """Distance to the nearest source with bounded distortion (Flex; ScaFi ``flexGradient``).

    A device changes its value only when needed: it snaps to ``c = min(g_nbr + d)`` where that
    is far below its value (``max(radius, 2 c) < g``); else, where its steepest slope to a
    neighbour, ``(g - g_nbr) / d`` with ``d >= delta * radius``, exceeds ``1 + epsilon`` (or
    falls below ``1 - epsilon``), it moves to that neighbour's value plus ``(1 ± epsilon) d``;
    otherwise it keeps its value. At rest every slope is within ``[1 - epsilon, 1 + epsilon]``.

    Args:
        source: boolean field ``(B, N)``.
        epsilon: the tolerated distortion of the slope (>= 0).
        radius: the communication radius in metres.
        delta: the shortest distance a slope is measured over, as a fraction of ``radius``.
        metric: neighbour distances (default ``nbr_range``).
    Returns:
        ``(B, N)`` distances; +inf before any source is reachable.
    """
    eps, r, dl = float(epsilon), float(radius), float(delta)
    if not eps >= 0 or not r > 0 or not dl >= 0:
        raise ValueError(
            f"flex_gradient: need epsilon >= 0, radius > 0, delta >= 0; got {epsilon}, "
            f"{radius}, {delta}"
        )
    m = metric_field(metric)
    d = mux(m >= dl * r, m, dl * r)

    def step(g: Field) -> Field:
        g_n = nbr(g)
        constraint = (g_n + d).min(include_self=False)
        equal = g == g_n  # (both +inf: no slope, and no inf - inf)
        slope = mux(equal, 0.0, (g - mux(equal, 0.0, g_n)) / d)
        steepest = slope.max(include_self=False)
        g_at, m_at = slope.max_select((g_n, m), include_self=False)
        snap = (g > r) & (g > constraint * 2.0)
        up = g_at + (1.0 + eps) * m_at
        down = g_at + (1.0 - eps) * m_at
        kept = mux(steepest > 1.0 + eps, up, mux(steepest < 1.0 - eps, down, g))
        return mux(source, 0.0, mux(snap, constraint, kept))

    return rep(np.inf, step)


__all__ = ["bis_gradient", "crf_gradient", "flex_gradient"]
