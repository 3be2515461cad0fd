"""How the swarm moves: speed, alignment (the Vicsek order parameter), spread, centroid.

Every function here is a :data:`~.frame.FrameMetric` (``(frame, xp) -> (B,)``) or makes one;
removed devices (``frame.alive`` false) are ignored.
"""

from __future__ import annotations

from typing import Any

from .frame import Frame, FrameMetric, alive_mean, length


def speed(frame: Frame, xp: Any) -> Any:
    """Mean applied speed of the alive devices, m/s: ``mean_i |v_i|``."""
    return alive_mean(length(frame.velocity, xp), frame.alive, xp)


def order(frame: Frame, xp: Any) -> Any:
    """Vicsek order parameter, dimensionless in 0..1: ``|Σ_i v_i/|v_i|| / N_alive``.

    Devices standing still (``|v_i| = 0``) add nothing. About ``1/√N`` for random headings,
    1 when every device flies the same way.
    """
    v = frame.velocity
    s = length(v, xp)
    h = xp.where((s > 0)[..., None], v / xp.where(s > 0, s, 1.0)[..., None], 0.0)
    h = xp.where(frame.alive[..., None], h, 0.0)
    return length(h.sum(axis=1), xp) / xp.maximum(frame.alive.sum(axis=-1), 1)


def spread(frame: Frame, xp: Any) -> Any:
    """RMS distance of the alive devices from their centroid ``c``, m: ``√(mean_i |p_i − c|²)``."""
    alive = frame.alive[..., None]
    n = xp.maximum(frame.alive.sum(axis=-1), 1)[:, None]
    c = xp.where(alive, frame.positions, 0.0).sum(axis=1) / n
    d2 = ((frame.positions - c[:, None, :]) ** 2).sum(axis=-1)
    return xp.sqrt(xp.where(frame.alive, d2, 0.0).sum(axis=-1) / n[:, 0])


def centroid_axis(axis: int) -> FrameMetric:
    """Metric: one coordinate of the alive devices' centroid, m: ``mean_i p_i[axis]``.

    Args:
        axis: 0 for x, 1 for y, 2 for z.
    """

    def fn(frame: Frame, xp: Any) -> Any:
        return alive_mean(frame.positions[..., axis], frame.alive, xp)

    return fn


__all__ = ["centroid_axis", "order", "speed", "spread"]
