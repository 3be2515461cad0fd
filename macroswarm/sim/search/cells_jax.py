"""JAX cell-grid search (``"cells"``): a static grid of cells over a box, for large swarms.

Devices outside the box are clamped into the border cells (still exact). A run above the cell
capacity or a degree above ``K - 1`` sets the replica's overflow flag.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .dense_jax import lowest_ids
from .plan import SearchPlan


def _grid(plan: SearchPlan) -> tuple[float, int, int]:
    """(cell side, columns nx, rows ny) of a plan's static cell grid."""
    span = max(plan.box_max[0] - plan.box_min[0], plan.box_max[1] - plan.box_min[1])
    side = plan.cell_size * (1.0 + 1e-6) + 8.0 * float(np.finfo(np.float64).eps) * span
    nx = max(1, int(np.ceil((plan.box_max[0] - plan.box_min[0]) / side)))
    ny = max(1, int(np.ceil((plan.box_max[1] - plan.box_min[1]) / side)))
    return side, nx, ny


def _cell_of(xp: Any, pos: Any, plan: SearchPlan) -> tuple[Any, Any]:
    """Integer cell coordinates ``(cx, cy)`` ``(B, N)``, clamped into the grid."""
    side, nx, ny = _grid(plan)

    def coord(x: Any, origin: float, m: int) -> Any:
        u = xp.floor((x - origin) / side)
        u = xp.where(xp.isfinite(u), u, 0.0)
        return xp.clip(u, 0, m - 1).astype(np.int64)

    return coord(pos[..., 0], plan.box_min[0], nx), coord(pos[..., 1], plan.box_min[1], ny)


def column_counts(positions: np.ndarray, alive: np.ndarray | None, plan: SearchPlan) -> int:
    """The most devices in 3 vertically adjacent cells (what ``cell_capacity`` must hold)."""
    _, nx, ny = _grid(plan)
    cx, cy = _cell_of(np, positions, plan)
    b = positions.shape[0]
    ok = np.ones(cx.shape, bool) if alive is None else alive
    counts = np.zeros((b, nx, ny + 2), np.int64)
    np.add.at(counts, (np.broadcast_to(np.arange(b)[:, None], cx.shape)[ok], cx[ok], cy[ok] + 1), 1)
    three = counts[:, :, :-2] + counts[:, :, 1:-1] + counts[:, :, 2:]
    return int(three.max()) if three.size else 0


def search(
    pos: Any, radius: Any, alive: Any, plan: SearchPlan, ranges: Any = None
) -> tuple[Any, Any, Any, Any]:
    """Cell-list search on a static grid (cells of side >= radius, numbered column by column).

    Devices are sorted by cell and processed in that order: the 3 cells of a column around a
    device are consecutive, so each device scans 3 contiguous runs (at most ``cell_capacity``
    devices each) of the sorted positions — cache-friendly reads. Devices outside the box are
    clamped into border cells (still exact). The ``K - 1`` first neighbours found are selected
    by counting bits, mapped to ids, sorted, and the rows put back in id order.
    """
    import jax.numpy as jnp

    b, n, _ = pos.shape
    _, nx, ny = _grid(plan)
    n_cells = nx * ny
    rcap = plan.cell_capacity
    cx, cy = _cell_of(jnp, pos, plan)
    cell = jnp.where(alive, cx * ny + cy, n_cells)
    order = jnp.argsort(cell, axis=1, stable=True)  # sorted position -> device id
    bi = jnp.arange(b)[:, None]
    counts = jnp.zeros((b, n_cells + 1), jnp.int64).at[bi, cell].add(1)
    starts = jnp.concatenate([jnp.zeros((b, 1), jnp.int64), jnp.cumsum(counts, axis=1)], axis=1)
    scell = jnp.take_along_axis(cell, order, axis=1)  # (B, N) in sorted order
    spos = jnp.take_along_axis(pos, order[..., None], axis=1)
    salive = scell < n_cells
    scx, scy = scell // ny, scell % ny
    col = scx[..., None] + jnp.arange(-1, 2)  # (B, N, 3): the 3 columns around a device
    inside = (col >= 0) & (col < nx) & salive[..., None]
    lo = col * ny + jnp.maximum(scy - 1, 0)[..., None]
    hi = col * ny + jnp.minimum(scy + 1, ny - 1)[..., None] + 1  # exclusive
    # outside the grid: an empty run [0, 0). No elementwise work after the gathers: XLA would
    # fuse it into the per-candidate loop below and redo it for every candidate (5x slower)
    lo, hi = jnp.where(inside, lo, 0), jnp.where(inside, hi, 0)
    ends = jnp.take_along_axis(starts, jnp.concatenate([lo, hi], axis=2).reshape(b, -1), axis=1)
    ends = ends.reshape(b, n, 6)
    first, last = ends[..., :3], ends[..., 3:]
    r = jnp.arange(rcap)
    at = first[..., None] + r  # (B, N, 3, rcap) sorted positions of the candidates
    in_run = (at < last[..., None]).reshape(b, n, 3 * rcap)
    at = jnp.minimum(at, n - 1).reshape(b, n, 3 * rcap)
    other = jnp.take_along_axis(spos, at.reshape(b, -1, 1), axis=1).reshape(b, n, -1, 3)
    delta = other - spos[:, :, None, :]
    d2 = (delta[..., 0] * delta[..., 0] + delta[..., 1] * delta[..., 1]) + (
        delta[..., 2] * delta[..., 2]
    )
    me = jnp.arange(n, dtype=jnp.int64)
    ok = in_run & (at != me[None, :, None]) & (d2 <= (radius * radius)[:, None, None])
    if ranges is not None:  # (B, N) squared ranges (:mod:`.ranges`), here in sorted order
        rs = jnp.take_along_axis(ranges, order, axis=1)
        rho_j = jnp.take_along_axis(rs, at.reshape(b, -1), axis=1).reshape(at.shape)
        # a range known before the pass: one consumer of the candidates. Counting them first
        # (to lower the range in the same tick) made XLA redo the candidates' gathers for
        # every consumer: the search 3-4x slower in a crowd
        ok = ok & (d2 <= jnp.minimum(rs[..., None], rho_j))
    slots = plan.capacity - 1
    sel, degree = lowest_ids(jnp, ok, slots)  # candidate numbers, 3·rcap where none
    c = 3 * rcap
    q = jnp.take_along_axis(at, jnp.minimum(sel, c - 1), axis=2)  # sorted positions
    nbr = jnp.take_along_axis(order, q.reshape(b, -1), axis=1).reshape(q.shape)
    rows = jnp.sort(jnp.where(sel < c, nbr, n), axis=2)  # ids, ascending
    # back to id order: row of device order[p] is rows[p]
    inv = jnp.zeros((b, n), jnp.int64).at[bi, order].set(me[None, :])
    best = jnp.take_along_axis(rows, inv[..., None], axis=1)
    deg = jnp.take_along_axis(degree, inv, axis=1)
    selfs = jnp.broadcast_to(me[None, :, None], (b, n, 1))
    nv = best < n
    idx = jnp.concatenate([selfs, jnp.where(nv, best, selfs)], axis=2)
    valid = jnp.concatenate([jnp.ones((b, n, 1), bool), nv], axis=2)
    overflow = (
        jnp.any((last - first) > rcap, axis=(1, 2))
        | jnp.any(deg > slots, axis=1)
        | (radius > plan.cell_size * (1.0 + 5e-7))
    )
    return idx, valid, overflow, jnp.max(deg)
