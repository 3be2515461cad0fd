"""JAX cell-list search (``"cells"``): the devices sorted by cell, for large swarms.

The cells are squares of half the plan's ``cell_size`` (``>=`` every range) over the whole
plane, from the plan's ``origin``: no box to outgrow. A device scans the cells within its own
range: ``±1`` cell where its range is at most half the cell size (a crowded device under the
adaptive range), ``±2`` otherwise — 5 columns of cells, each a contiguous run of the devices
sorted by cell (found by binary search). Its *candidates* are the devices in those runs, ``T``
of them.

What a tick costs follows the local density, not the most crowded place: the devices are
sorted by ``T`` and split into ``G = len(plan.candidates)`` equal groups, group ``g`` scanning
``plan.candidates[g]`` candidates per device (ascending capacities). A sparse lattice and a
dense stream of the same swarm pay for their own candidates (a 10 000-drone V forming: 0.9 M
candidates a tick instead of 3.2 M with one capacity for all).

A device with more candidates than its group holds, or a degree above ``K - 1``, sets the
replica's overflow flag.
"""

from __future__ import annotations

from typing import Any

from .cells_grid import DEAD, WIDTH, cell_keys, group_ends, in_reach, reach, windows
from .dense_jax import lowest_ids
from .plan import SearchPlan


def search(
    pos: Any, radius: Any, alive: Any, plan: SearchPlan, ranges: Any = None
) -> tuple[Any, Any, Any, Any]:
    """Cell-list search over the whole plane, each device's cost its own candidates.

    Devices are sorted by cell key (column by column), so a column of cells around a device is
    a contiguous run of the sorted devices (its ends found by binary search on the keys); a
    device's candidates are up to ``WIDTH`` such runs, numbered ``0 .. T - 1`` one after the
    other. The devices are then sorted by ``T`` and each group scans its capacity of candidate
    numbers (a number is turned into a sorted position by adding the gaps between the runs
    before it: no gather). The ``K - 1`` first neighbours found are selected by counting bits,
    mapped to ids, sorted, and the rows put back in id order.
    """
    import jax.numpy as jnp

    b, n, _ = pos.shape
    key, cx, cy = cell_keys(jnp, pos, alive, plan)
    dense, grid = dense_keys(jnp, key, cx, cy)
    order, sdense = sort_by(jnp, dense, n)  # cell-sorted position -> device id
    skey = jnp.take_along_axis(key, order, axis=1)

    def by_cell(x: Any) -> Any:  # everything below in cell-sorted order
        return jnp.take_along_axis(x, order.reshape(order.shape + (1,) * (x.ndim - 2)), axis=1)

    spos = by_cell(pos)
    rs = None if ranges is None else by_cell(ranges)
    h = reach(jnp, radius, rs, plan, (b, n))
    # the candidates' coordinates (and ranges) one scalar array each: a gather of scalars
    # is cheaper than one of rows on CPU
    flat_of = [spos[..., d].reshape(-1) for d in range(3)] + (
        [] if rs is None else [rs.reshape(-1)]
    )
    ends = window_ends(jnp, skey, sdense, by_cell(cx), by_cell(cy), h, grid)
    scans = in_reach(jnp, skey != DEAD, h)  # alive, in cell-sorted order
    first = jnp.where(scans, ends[..., :WIDTH], 0)
    length = jnp.where(scans, ends[..., WIDTH:] - ends[..., :WIDTH], 0)
    total = length.sum(axis=2)
    tord, ttot = sort_by(jnp, total, n)  # T-sorted position -> cell-sorted one
    cum = jnp.cumsum(length, axis=2) - length  # where each run starts among the candidates
    jump = first[..., 1:] - (first[..., :-1] + length[..., :-1])  # gap before each next run
    slots = plan.capacity - 1
    rows, degrees = [], []
    overflow = radius > plan.cell_size * (1.0 + 5e-7)
    a = 0
    for e, c in zip(group_ends(n, len(plan.candidates)), plan.candidates, strict=True):
        dev = tord[:, a:e]  # (B, m): the group's devices, cell-sorted positions
        m = e - a

        def of(x: Any, dev: Any = dev) -> Any:
            return jnp.take_along_axis(x, dev[..., None], axis=1)

        tot = ttot[:, a:e]
        k = jnp.arange(c)
        at = of(first[..., :1]) + k  # (B, m, c): candidate number -> sorted position
        starts_of, gaps = of(cum[..., 1:]), of(jump)
        for r in range(WIDTH - 1):
            at = at + jnp.where(k >= starts_of[..., r : r + 1], gaps[..., r : r + 1], 0)
        in_run = k < tot[..., None]
        at = jnp.where(in_run, at, 0)
        rows_at = (at + (jnp.arange(b, dtype=at.dtype) * n)[:, None, None]).reshape(-1)

        def other(d: int, rows_at: Any = rows_at, m: int = m) -> Any:  # (B, m, c)
            return flat_of[d].at[rows_at].get(mode="promise_in_bounds").reshape(b, m, c)

        me_at = of(spos)
        dx, dy, dz = (other(d) - me_at[:, :, None, d] for d in range(3))
        d2 = (dx * dx + dy * dy) + dz * dz  # the numpy search's order
        ok = in_run & (at != dev[..., None]) & (d2 <= (radius * radius)[:, None, None])
        if rs is not None:  # (B, N) squared ranges (:mod:`.ranges`), both ends within range
            rho_i = jnp.take_along_axis(rs, dev, axis=1)[..., None]
            ok = ok & (d2 <= jnp.minimum(rho_i, other(3)))
        sel, degree = lowest_ids(jnp, ok, slots)  # candidate numbers, c where none
        q = jnp.take_along_axis(at, jnp.minimum(sel, c - 1), axis=2)  # sorted positions
        nbr = jnp.take_along_axis(order, q.reshape(b, -1), axis=1).reshape(q.shape)
        rows.append(jnp.sort(jnp.where(sel < c, nbr, n), axis=2))  # ids, ascending
        degrees.append(degree)
        overflow = overflow | (tot[:, -1] > c)  # the group's largest T (sorted ascending)
        a = e
    me = jnp.arange(n, dtype=jnp.int64)
    ids = jnp.take_along_axis(order, tord, axis=1)  # T-sorted position -> device id
    inv, _ = sort_by(jnp, ids, n)  # device id -> T-sorted position (the inverse permutation)
    best = jnp.take_along_axis(jnp.concatenate(rows, axis=1), inv[..., None], axis=1)
    deg = jnp.take_along_axis(jnp.concatenate(degrees, axis=1), inv, axis=1)
    selfs = jnp.broadcast_to(me[None, :, None], (b, n, 1))
    nv = best < n
    idx = jnp.concatenate([selfs, jnp.where(nv, best, selfs)], axis=2)
    valid = jnp.concatenate([jnp.ones((b, n, 1), bool), nv], axis=2)
    overflow = overflow | jnp.any(deg > slots, axis=1)
    return idx, valid, overflow, jnp.max(deg)


def dense_keys(jnp: Any, key: Any, cx: Any, cy: Any) -> tuple[Any, tuple[Any, ...]]:
    """``(B, N)`` int64 keys in the order of the cell keys ``key`` (:data:`DEAD` last), counted
    from the swarm's lowest cell: ``(cx - cx₀) · rows + (cy - cy₀)``, the dead after the
    last cell — a range of the swarm's cells, not of ``2^62`` (:func:`sort_by` packs them);
    and the grid ``(cx₀, cy₀, rows, cols, wide)`` (``wide``: the keys are ``key`` itself)."""
    live = key != DEAD
    big = jnp.int64(2**62)
    x0 = jnp.min(jnp.where(live, cx, big))
    y0 = jnp.min(jnp.where(live, cy, big))
    rows = jnp.max(jnp.where(live, cy, -big)) - y0 + 1
    cols = jnp.max(jnp.where(live, cx, -big)) - x0 + 1
    d = (cx - x0) * rows + (cy - y0)
    # a swarm spread over more than 2^31 cells a side: the cell keys themselves
    wide = (rows > 2**31) | (cols > 2**31) | ~jnp.any(live)
    return jnp.where(wide, key, jnp.where(live, d, cols * rows)), (x0, y0, rows, cols, wide)


TABLE = 4
""":func:`window_ends` counts the devices per cell in a table of ``TABLE · N`` cells per
replica where the swarm's cells fit (else it searches the sorted keys)."""


def window_ends(
    jnp: Any, skey: Any, sdense: Any, cx: Any, cy: Any, h: Any, grid: tuple[Any, ...]
) -> Any:
    """``(B, N, 2 · WIDTH)`` the sorted positions bounding every device's window columns
    (first the ``WIDTH`` starts, then the ends): ``searchsorted(skey, window keys, "left")``.

    Where the swarm's cells (``rows · cols``, :func:`dense_keys`) fit in :data:`TABLE` ``· N``,
    from a table of where each cell starts (a scatter-add of the devices per cell and a
    cumulative sum: no binary search); else by binary search. The same positions either way
    for every non-empty column; an empty column's start is 0 there (its start is never
    used: :func:`search` adds only the gaps between the columns it scans).
    """
    import jax

    b, n = skey.shape
    x0, y0, rows, cols, wide = grid
    size = TABLE * n

    def table(_: Any) -> Any:
        cells = jnp.minimum(sdense, size)  # the dead: past every cell
        flat = (cells + jnp.arange(b, dtype=cells.dtype)[:, None] * (size + 1)).reshape(-1)
        count = jnp.zeros(b * (size + 1), jnp.int32).at[flat].add(1, mode="promise_in_bounds")
        start = jnp.cumsum(count.reshape(b, size + 1), axis=1, dtype=jnp.int32) - count.reshape(
            b, size + 1
        )
        dx = jnp.arange(-(WIDTH // 2), WIDTH // 2 + 1)
        col = (cx - x0)[..., None] + dx  # (B, N, WIDTH)
        inside = (col >= 0) & (col < cols)
        lo_r = jnp.clip((cy - h - y0)[..., None], 0, rows)
        hi_r = jnp.clip((cy + h + 1 - y0)[..., None], 0, rows)
        base = jnp.where(inside, col * rows, 0)
        q = jnp.concatenate([base + lo_r, base + hi_r], axis=2)
        q = jnp.where(jnp.concatenate([inside, inside], axis=2), q, 0)
        got = jnp.take_along_axis(start, q.reshape(b, -1), axis=1).reshape(b, n, -1)
        return got.astype(jnp.int64)

    def search(_: Any) -> Any:
        lo, hi = windows(jnp, cx, cy, h)
        find = jax.vmap(lambda k, q: jnp.searchsorted(k, q, side="left", method="scan"))
        got = find(skey, jnp.concatenate([lo, hi], axis=2).reshape(b, -1))
        return got.reshape(b, n, -1).astype(jnp.int64)

    fits = ~wide & (rows * cols <= size)
    return jax.lax.cond(fits, table, search, None)


def sort_by(jnp: Any, key: Any, n: int) -> tuple[Any, Any]:
    """``(order, sorted)`` ``(B, n)``: the stable ascending order of the int64 ``key`` and the
    sorted keys (``jnp.argsort(key, stable=True)`` and ``key`` taken in that order).

    Where every key fits below ``2^(63 - log2 n)`` (cell keys of a swarm within ``2^20``
    cells a side, candidate counts, ids), one sort of ``key · 2^bits + position`` (the position
    breaks ties: stable) — several times cheaper than an argsort on CPU; else the argsort.
    """
    import jax

    bits = max(1, int(n - 1).bit_length())
    pos = jnp.arange(n, dtype=jnp.int64)
    lo, hi = jnp.min(key), jnp.max(key)
    fits = (hi - lo) < (jnp.int64(1) << (62 - bits))

    def packed(_: Any) -> tuple[Any, Any]:
        s = jnp.sort(((key - lo) << bits) | pos[None, :], axis=1)
        return s & ((jnp.int64(1) << bits) - 1), (s >> bits) + lo

    def general(_: Any) -> tuple[Any, Any]:
        o = jnp.argsort(key, axis=1, stable=True)
        return o, jnp.take_along_axis(key, o, axis=1)

    return jax.lax.cond(fits, packed, general, None)
