"""Neighbour search for a moving swarm, per tick, in the slot layout of :mod:`.neighbours`.

Slot 0 is the device itself; slots ``1..K-1`` hold its unit-disk neighbours (true distance
``<= radius``, both alive) by ascending id; unused slots hold the device itself, invalid.

* numpy: the exact cell list :func:`~.neighbours.unit_disk_neighbours`; the capacity ``K``
  grows as needed (never truncated).
* JAX: a fixed capacity ``K`` (static, part of the compiled program) and an overflow flag per
  replica. ``"dense"`` compares all pairs of a replica (fast for the small swarms of the paper:
  ``N`` up to a few hundred); ``"cells"`` sorts the devices into a static grid of cells over a
  box (devices outside are clamped into the border cells: still exact) and scans, for each
  device, the 3 runs of sorted devices of the 3 × 3 cells around it (see :func:`_cells_jax`;
  about 2x faster than :func:`~.neighbours.neighbours_jax` here). Neither sorts the candidate
  lists: the ``K - 1`` lowest ids are picked by counting bits (``cells`` then sorts only those).
  An overflow (a degree above ``K - 1``, a run above the cell capacity) makes the runner redo
  the run (or the chunk) with larger capacities.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .neighbours import unit_disk_neighbours

DENSE_MAX_N = 512  # JAX: all-pairs search up to this many devices per replica


@dataclass(frozen=True)
class Plan:
    """Static (compile-time) neighbour-search parameters for JAX.

    Attributes:
        capacity: slots K per device, self included.
        method: ``"dense"`` or ``"cells"``.
        cell_capacity: devices in 3 adjacent cells of a column (``"cells"``).
        box_min, box_max: ``(x, y)`` corners of the cell grid, m (``"cells"``).
        cell_size: the cells' side, m (``>=`` every replica's radius).
    """

    capacity: int
    method: str = "dense"
    cell_capacity: int = 0
    box_min: tuple[float, float] = (0.0, 0.0)
    box_max: tuple[float, float] = (0.0, 0.0)
    cell_size: float = 1.0

    def grown(self, n: int, needed: int | None, lo: Any = None, hi: Any = None) -> Plan:
        """A plan with larger capacities after an overflow (capped at ``n`` devices).

        Args:
            n: devices per replica.
            needed: the largest ``degree + 1`` seen (dense search), or None if unknown.
            lo, hi: ``(3,)`` range of the positions seen (to refit the cell grid's box).
        """
        if self.method == "dense":
            # generous steps: every re-allocation costs a recompilation and a redone chunk
            # (a swarm forming a V from a lattice grew 12 -> 18 -> 24 -> 32 in steps of 1.25x,
            # and grows 12 -> 21 -> 33 in steps of 1.5x)
            need = max(needed or 0, self.capacity + 1)
            return replace(self, capacity=min(n, max(need + 8, int(np.ceil(need * 1.5)))))
        box_min, box_max = self.box_min, self.box_max
        if lo is not None:
            box_min, box_max = _box(np.asarray(lo), np.asarray(hi), self.cell_size)
        return replace(
            self,
            capacity=min(n, int(np.ceil(self.capacity * 1.5))),
            cell_capacity=min(n, 2 * self.cell_capacity),
            box_min=box_min,
            box_max=box_max,
        )

    def config(self) -> dict[str, Any]:
        out: dict[str, Any] = {"capacity": self.capacity, "method": self.method}
        if self.method == "cells":
            out.update(
                cell_capacity=self.cell_capacity,
                box_min=list(self.box_min),
                box_max=list(self.box_max),
                cell_size=self.cell_size,
            )
        return out


def _box(lo: np.ndarray, hi: np.ndarray, cell: float) -> tuple[tuple, tuple]:
    margin = 2.0 * cell
    return (
        (float(lo[0] - margin), float(lo[1] - margin)),
        (float(hi[0] + margin), float(hi[1] + margin)),
    )


def initial_plan(
    positions: np.ndarray, radius: np.ndarray, capacity: int | None, method: str | None
) -> tuple[Plan, int]:
    """A JAX plan with headroom from the initial positions; also the initial max degree."""
    b, n, _ = positions.shape
    idx, valid = unit_disk_neighbours(positions, radius)
    need = int(valid.sum(axis=2).max())  # max degree + 1
    if capacity is None:
        k = min(n, max(need + 4, int(np.ceil(need * 1.5))))
    else:
        k = min(n, max(int(capacity), need))
    if method is None:
        method = "dense" if n <= DENSE_MAX_N else "cells"
    if method not in ("dense", "cells"):
        raise ValueError(f"neighbour search method must be 'dense' or 'cells', got {method!r}")
    if method == "dense":
        return Plan(k), need
    cell = float(radius.max())
    lo, hi = positions.reshape(-1, 3).min(axis=0), positions.reshape(-1, 3).max(axis=0)
    box_min, box_max = _box(lo, hi, cell)
    plan = Plan(k, "cells", 1, box_min, box_max, cell)
    occ = column_counts(positions, None, plan)
    return replace(plan, cell_capacity=min(n, max(8, int(np.ceil(occ * 1.5)) + 4))), need


def search_numpy(pos: np.ndarray, radius: np.ndarray, alive: np.ndarray, k: int):
    """``(idx, valid, K)``: exact neighbours, padded to at least ``k`` slots."""
    idx, valid = unit_disk_neighbours(pos, radius, active=alive)
    kk = idx.shape[2]
    if kk < k:
        idx, valid = pad_slots(np, idx, valid, k)
    return idx, valid, max(k, kk)


def pad_slots(xp: Any, idx: Any, valid: Any, k: int) -> tuple[Any, Any]:
    """Pad a slot layout to ``k`` slots (self id, invalid)."""
    b, n, kk = idx.shape
    if kk >= k:
        return idx, valid
    selfs = xp.broadcast_to(xp.arange(n, dtype=idx.dtype)[None, :, None], (b, n, k - kk))
    return (
        xp.concatenate([idx, selfs], axis=2),
        xp.concatenate([valid, xp.zeros((b, n, k - kk), dtype=bool)], axis=2),
    )


def search_jax(pos: Any, radius: Any, alive: Any, plan: Plan) -> tuple[Any, Any, Any, Any]:
    """``(idx (B,N,K) int64, valid, overflow (B,), max_degree ())`` inside jit."""
    import jax.numpy as jnp

    if plan.method == "cells":
        return _cells_jax(pos, radius, alive, plan)
    b, n, _ = pos.shape
    d = pos[:, None, :, :] - pos[:, :, None, :]  # (B, N, N, 3): p_j - p_i at [i, j]
    d2 = (d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) + d[..., 2] * d[..., 2]
    ids = jnp.arange(n, dtype=jnp.int64)
    ok = (
        (d2 <= (radius * radius)[:, None, None])
        & (ids[None, :] != ids[:, None])[None]
        & alive[:, :, None]
        & alive[:, None, :]
    )
    slots = plan.capacity - 1
    best, degree = _lowest_ids(jnp, ok, slots)
    selfs = jnp.broadcast_to(ids[None, :, None], (b, n, 1))
    nv = best < n
    idx = jnp.concatenate([selfs, jnp.where(nv, best, selfs)], axis=2)
    valid = jnp.concatenate([jnp.ones((b, n, 1), bool), nv], axis=2)
    overflow = jnp.any(degree > slots, axis=1)
    return idx, valid, overflow, jnp.max(degree)


def _lowest_ids(jnp: Any, ok: Any, slots: int) -> tuple[Any, Any]:
    """The ``slots`` smallest ``j`` with ``ok[b, i, j]`` (``C = ok.shape[2]`` where fewer), and
    the counts of true values per row.

    ``ok`` is packed into 64-bit words; the ``s``-th set bit is found by counting set bits
    (a popcount per word, then a 6-step binary search inside the word) — no sort, no loop:
    several times faster on CPU than sorting the candidate ids.
    """
    import jax

    b, n, c = ok.shape
    words = -(-c // 64)
    one = jnp.uint64(1)
    okp = jnp.pad(ok, ((0, 0), (0, 0), (0, words * 64 - c))).reshape(b, n, words, 64)
    w = okp.astype(jnp.uint64) << jnp.arange(64, dtype=jnp.uint64)
    for half in (32, 16, 8, 4, 2, 1):  # OR the 64 disjoint bits together (a tree of 6 steps)
        w = w[..., :half] | w[..., half : 2 * half]
    w = w[..., 0]  # (B, N, W)
    pc = jax.lax.population_count(w).astype(jnp.int64)
    degree = pc.sum(axis=2)
    s = jnp.arange(slots, dtype=jnp.int64)  # the slot: the s-th smallest neighbour id
    if words == 1:
        word, rest = w, s[None, None, :] + jnp.zeros((b, n, 1), jnp.int64)
        base = 0
        w_s = jnp.broadcast_to(word, (b, n, slots))
    else:
        cum = jnp.cumsum(pc, axis=2)  # set bits in words 0..w
        k = (cum[:, :, None, :] <= s[None, None, :, None]).sum(axis=3)  # the word holding s
        k = jnp.minimum(k, words - 1)
        before = jnp.take_along_axis(cum - pc, k, axis=2)
        w_s = jnp.take_along_axis(w, k, axis=2)
        rest = s[None, None, :] - before
        base = k * 64
    lo = jnp.zeros((b, n, slots), jnp.uint64)
    for step in (32, 16, 8, 4, 2, 1):
        mid = lo + jnp.uint64(step)
        below = jax.lax.population_count(w_s & ((one << mid) - one)).astype(jnp.int64)
        lo = jnp.where(below <= rest, mid, lo)
    j = base + lo.astype(jnp.int64)
    return jnp.where(s[None, None, :] < degree[..., None], j, c), degree


def _grid(plan: Plan) -> tuple[float, int, int]:
    """(cell side, columns nx, rows ny) of a plan's static cell grid."""
    span = max(plan.box_max[0] - plan.box_min[0], plan.box_max[1] - plan.box_min[1])
    side = plan.cell_size * (1.0 + 1e-6) + 8.0 * float(np.finfo(np.float64).eps) * span
    nx = max(1, int(np.ceil((plan.box_max[0] - plan.box_min[0]) / side)))
    ny = max(1, int(np.ceil((plan.box_max[1] - plan.box_min[1]) / side)))
    return side, nx, ny


def _cell_of(xp: Any, pos: Any, plan: Plan) -> tuple[Any, Any]:
    """Integer cell coordinates ``(cx, cy)`` ``(B, N)``, clamped into the grid."""
    side, nx, ny = _grid(plan)

    def coord(x: Any, origin: float, m: int) -> Any:
        u = xp.floor((x - origin) / side)
        u = xp.where(xp.isfinite(u), u, 0.0)
        return xp.clip(u, 0, m - 1).astype(np.int64)

    return coord(pos[..., 0], plan.box_min[0], nx), coord(pos[..., 1], plan.box_min[1], ny)


def column_counts(positions: np.ndarray, alive: np.ndarray | None, plan: Plan) -> int:
    """The most devices in 3 vertically adjacent cells (what ``cell_capacity`` must hold)."""
    _, nx, ny = _grid(plan)
    cx, cy = _cell_of(np, positions, plan)
    b = positions.shape[0]
    ok = np.ones(cx.shape, bool) if alive is None else alive
    counts = np.zeros((b, nx, ny + 2), np.int64)
    np.add.at(counts, (np.broadcast_to(np.arange(b)[:, None], cx.shape)[ok], cx[ok], cy[ok] + 1), 1)
    three = counts[:, :, :-2] + counts[:, :, 1:-1] + counts[:, :, 2:]
    return int(three.max()) if three.size else 0


def _cells_jax(pos: Any, radius: Any, alive: Any, plan: Plan) -> tuple[Any, Any, Any, Any]:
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
    slots = plan.capacity - 1
    sel, degree = _lowest_ids(jnp, ok, slots)  # candidate numbers, 3·rcap where none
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
