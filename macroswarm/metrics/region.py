"""Where the swarm is: distance to a point, the share inside a box, the share of a box covered."""

from __future__ import annotations

from typing import Any

import numpy as np

from .frame import Frame, FrameMetric, alive_mean, length


def distance_to(point: Any) -> FrameMetric:
    """Metric: mean distance of the alive devices from a fixed point ``q``, m:
    ``mean_i |p_i − q|``.

    Args:
        point: ``(3,)`` the point, m.
    """
    q = np.asarray(point, dtype=float)

    def fn(frame: Frame, xp: Any) -> Any:
        return alive_mean(length(frame.positions - q, xp), frame.alive, xp)

    return fn


def inside_box(low: Any, high: Any) -> FrameMetric:
    """Metric: fraction (0..1) of the alive devices inside the xy box ``[low, high]``
    (boundary included, 1e-9 m tolerance).

    Args:
        low, high: ``(2,)`` (or longer; only x, y are used) opposite corners, m.
    """
    lo, hi = np.asarray(low, dtype=float)[:2], np.asarray(high, dtype=float)[:2]

    def fn(frame: Frame, xp: Any) -> Any:
        xy = frame.positions[..., :2]
        inside = ((xy >= lo - 1e-9) & (xy <= hi + 1e-9)).all(axis=-1)
        return alive_mean(inside * 1.0, frame.alive, xp)

    return fn


def occupied_cells(low: Any, high: Any, cells: int) -> FrameMetric:
    """Metric: fraction (0..1) of the ``cells × cells`` cells of the xy box ``[low, high]`` that
    hold at least one alive device now (devices outside count in the nearest border cell).

    Args:
        low, high: ``(2,)`` opposite corners, m.
        cells: cells per side.
    """
    lo, hi = np.asarray(low, dtype=float)[:2], np.asarray(high, dtype=float)[:2]
    size = (hi - lo) / cells

    def fn(frame: Frame, xp: Any) -> Any:
        ij = xp.clip(((frame.positions[..., :2] - lo) // size).astype(np.int64), 0, cells - 1)
        cell = ij[..., 0] * cells + ij[..., 1]  # (B, N)
        hit = (cell[..., None] == xp.arange(cells * cells)) & frame.alive[..., None]
        return hit.any(axis=1).mean(axis=-1) * 1.0

    return fn


__all__ = ["distance_to", "inside_box", "occupied_cells"]
