"""The cell grid of the ``"cells"`` search (:mod:`.cells_jax`), on numpy and JAX alike.

The cells are squares of half a plan's ``cell_size`` over the whole plane from its ``origin``;
a device's *window* is ``WIDTH`` columns of cells around its own, ``±1`` or ``±2`` cells high
(:func:`reach`), and its *candidates* the devices in that window. :func:`candidate_counts` and
:func:`capacities_for` size a plan's ``candidates`` from them (:mod:`.plan`).
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np


class Grid(Protocol):
    """Where the cells lie (a :class:`~.plan.SearchPlan` is one)."""

    @property
    def origin(self) -> tuple[float, float]:
        """``(x, y)`` a corner of one of the cells, m."""
        ...

    @property
    def cell_size(self) -> float:
        """The largest range the cells serve, m (the cells' side is half of it)."""
        ...


WIDTH = 5
"""Columns of a device's window (``±2`` cells of half the cell size)."""


LIMIT = 2**29  # cell coordinates are clipped to ±this (positions beyond 5e8 cell sides)
BIAS = 2**30  # added to the coordinates: keys are non-negative, a window's never borrows
DEAD = np.int64(2**62)  # the key of a device that takes no part (after every live key)


def side(plan: Grid) -> float:
    """The cells' side, m: half ``cell_size``, widened by 1e-6 (a link within half the cell
    size then never spans more than one cell boundary, rounding included)."""
    return 0.5 * plan.cell_size * (1.0 + 1e-6)


def cell_keys(xp: Any, pos: Any, alive: Any, plan: Grid) -> tuple[Any, Any, Any]:
    """``(key, cx, cy)`` ``(B, N)`` int64: every device's cell coordinates (biased) and its
    sort key ``cx · 2³¹ + cy`` (:data:`DEAD` where not alive)."""
    size = side(plan)

    def coord(x: Any, origin: float) -> Any:
        u = xp.floor((x - origin) / size)
        u = xp.where(xp.isfinite(u), u, 0.0)
        return xp.clip(u, -LIMIT, LIMIT).astype(np.int64) + BIAS

    cx, cy = coord(pos[..., 0], plan.origin[0]), coord(pos[..., 1], plan.origin[1])
    return xp.where(alive, (cx << 31) | cy, DEAD), cx, cy


def reach(xp: Any, radius: Any, ranges: Any, plan: Grid, shape: tuple) -> Any:
    """Every device's window half-width in cells, ``(B, N)``: 1 where its range is at most
    half the cell size (then every link is within one cell of half that size), else 2."""
    r2 = (radius * radius)[:, None] if ranges is None else ranges
    near = 4.0 * r2 <= plan.cell_size * plan.cell_size
    return xp.broadcast_to(xp.where(near, 1, 2), shape)


def windows(xp: Any, cx: Any, cy: Any, h: Any) -> tuple[Any, Any]:
    """The keys bounding every device's window, ``(lo, hi)`` ``(B, N, WIDTH)``: column ``dx``
    holds the cells ``(cx + dx, cy − h .. cy + h)``, keys ``lo <= key < hi``."""
    dx = xp.arange(-(WIDTH // 2), WIDTH // 2 + 1)
    col = (cx[..., None] + dx) << 31
    return col | (cy - h)[..., None], col | (cy + h + 1)[..., None]


def in_reach(xp: Any, ok: Any, h: Any) -> Any:
    """``(B, N, WIDTH)``: the columns a device's window has (``|dx| <= h``; none if dead)."""
    dx = xp.arange(-(WIDTH // 2), WIDTH // 2 + 1)
    return ok[..., None] & (xp.abs(dx) <= h[..., None])


def group_ends(n: int, groups: int) -> list[int]:
    """End (exclusive) of each of ``groups`` equal groups of ``n`` devices sorted by ``T``."""
    return [int(round(n * (g + 1) / groups)) for g in range(groups)]


def candidate_counts(
    positions: np.ndarray,
    alive: np.ndarray | None,
    radius: np.ndarray,
    plan: Grid,
    ranges: np.ndarray | None = None,
) -> np.ndarray:
    """``(B, N)`` candidates ``T`` of every device (numpy; what the capacities
    ``plan.candidates`` must hold, group by group, once sorted)."""
    b, n, _ = positions.shape
    ok = np.ones((b, n), bool) if alive is None else np.asarray(alive, bool)
    key, cx, cy = cell_keys(np, positions, ok, plan)
    h = reach(np, np.asarray(radius, float).reshape(b), ranges, plan, (b, n))
    lo, hi = windows(np, cx, cy, h)
    skey = np.sort(key, axis=1)
    length = np.stack(
        [np.searchsorted(k, e, side="left") - np.searchsorted(k, s_, side="left")
         for k, s_, e in zip(skey, lo, hi, strict=True)]
    )  # fmt: skip
    return np.where(in_reach(np, ok, h), length, 0).sum(axis=2)


def capacities_for(counts: np.ndarray, groups: int, n: int) -> tuple[int, ...]:
    """The smallest ascending capacities of ``groups`` groups for the counts ``(B, N)``."""
    t = np.sort(counts, axis=1)
    need = [int(t[:, e - 1].max()) if t.size else 0 for e in group_ends(t.shape[1], groups)]
    return tuple(min(n, int(c)) for c in np.maximum.accumulate(need))
