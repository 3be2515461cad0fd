"""How far apart the devices are: nearest neighbour, the paper's ρ, the closest pair.

These compare every pair of devices of a replica: ``O(N²)`` per sample (fine for the paper's
swarms of tens to a few hundred devices).
"""

from __future__ import annotations

from typing import Any

from ..core.backend import smallest
from .frame import Frame, FrameMetric, alive_mean, length


def pair_distances(frame: Frame, xp: Any) -> Any:
    """``(B, N, N)`` distances between alive devices, m (``inf`` on the diagonal and for pairs
    with a removed device)."""
    p = frame.positions
    d = length(p[:, :, None, :] - p[:, None, :, :], xp)
    n = p.shape[1]
    ok = frame.alive[:, :, None] & frame.alive[:, None, :] & ~xp.eye(n, dtype=bool)[None]
    return xp.where(ok, d, xp.inf)


def nearest(frame: Frame, xp: Any) -> Any:
    """Mean distance of the alive devices to their nearest neighbour, m:
    ``mean_i min_{j≠i} |p_i − p_j|`` (a device alone counts 0)."""
    nn = pair_distances(frame, xp).min(axis=-1)
    return alive_mean(xp.where(xp.isfinite(nn), nn, 0.0), frame.alive, xp)


def nearest_k(k: int) -> FrameMetric:
    """Metric: mean distance to the ``k`` nearest devices, m (the paper's ρ with ``k = 3``):
    ``mean_i (1/k) Σ_{j ∈ kNN(i)} |p_i − p_j|`` (missing neighbours count 0).

    Args:
        k: how many nearest devices (>= 1).
    """

    def fn(frame: Frame, xp: Any) -> Any:
        d = smallest(xp, pair_distances(frame, xp), k)
        d = xp.where(xp.isfinite(d), d, 0.0).mean(axis=-1)
        return alive_mean(d, frame.alive, xp)

    return fn


def min_distance(frame: Frame, xp: Any) -> Any:
    """The closest pair of alive devices, m: ``min_{i≠j} |p_i − p_j|`` (``inf`` with < 2)."""
    return pair_distances(frame, xp).min(axis=(-1, -2))


__all__ = ["min_distance", "nearest", "nearest_k", "pair_distances"]
