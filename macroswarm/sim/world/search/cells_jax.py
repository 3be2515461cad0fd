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
    import jax
    import jax.numpy as jnp

    b, n, _ = pos.shape
    key, cx, cy = cell_keys(jnp, pos, alive, plan)
    order = jnp.argsort(key, axis=1, stable=True)  # cell-sorted position -> device id
    bi = jnp.arange(b)[:, None]

    def by_cell(x: Any) -> Any:  # everything below in cell-sorted order
        return jnp.take_along_axis(x, order.reshape(order.shape + (1,) * (x.ndim - 2)), axis=1)

    skey, spos = by_cell(key), by_cell(pos)
    rs = None if ranges is None else by_cell(ranges)
    h = reach(jnp, radius, rs, plan, (b, n))
    # the candidates' positions and ranges side by side: one gather per candidate, not two
    spack = spos if rs is None else jnp.concatenate([spos, rs[..., None]], axis=2)
    lo, hi = windows(jnp, by_cell(cx), by_cell(cy), h)
    find = jax.vmap(lambda k, q: jnp.searchsorted(k, q, side="left", method="scan"))
    ends = find(skey, jnp.concatenate([lo, hi], axis=2).reshape(b, -1)).reshape(b, n, -1)
    scans = in_reach(jnp, skey != DEAD, h)  # alive, in cell-sorted order
    first = jnp.where(scans, ends[..., :WIDTH], 0)
    length = jnp.where(scans, ends[..., WIDTH:] - ends[..., :WIDTH], 0)
    total = length.sum(axis=2)
    tord = jnp.argsort(total, axis=1, stable=True)  # T-sorted position -> cell-sorted one
    ttot = jnp.take_along_axis(total, tord, axis=1)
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
        other = jnp.take_along_axis(spack, at.reshape(b, -1, 1), axis=1)  # one gather
        other = other.reshape(b, m, c, spack.shape[2])
        delta = other[..., :3] - of(spos)[:, :, None, :]
        d2 = (delta[..., 0] * delta[..., 0] + delta[..., 1] * delta[..., 1]) + (
            delta[..., 2] * delta[..., 2]
        )
        ok = in_run & (at != dev[..., None]) & (d2 <= (radius * radius)[:, None, None])
        if rs is not None:  # (B, N) squared ranges (:mod:`.ranges`), both ends within range
            rho_i = jnp.take_along_axis(rs, dev, axis=1)[..., None]
            ok = ok & (d2 <= jnp.minimum(rho_i, other[..., 3]))
        sel, degree = lowest_ids(jnp, ok, slots)  # candidate numbers, c where none
        q = jnp.take_along_axis(at, jnp.minimum(sel, c - 1), axis=2)  # sorted positions
        nbr = jnp.take_along_axis(order, q.reshape(b, -1), axis=1).reshape(q.shape)
        rows.append(jnp.sort(jnp.where(sel < c, nbr, n), axis=2))  # ids, ascending
        degrees.append(degree)
        overflow = overflow | (tot[:, -1] > c)  # the group's largest T (sorted ascending)
        a = e
    me = jnp.arange(n, dtype=jnp.int64)
    ids = jnp.take_along_axis(order, tord, axis=1)  # T-sorted position -> device id
    inv = jnp.zeros((b, n), jnp.int64).at[bi, ids].set(me[None, :])
    best = jnp.take_along_axis(jnp.concatenate(rows, axis=1), inv[..., None], axis=1)
    deg = jnp.take_along_axis(jnp.concatenate(degrees, axis=1), inv, axis=1)
    selfs = jnp.broadcast_to(me[None, :, None], (b, n, 1))
    nv = best < n
    idx = jnp.concatenate([selfs, jnp.where(nv, best, selfs)], axis=2)
    valid = jnp.concatenate([jnp.ones((b, n, 1), bool), nv], axis=2)
    overflow = overflow | jnp.any(deg > slots, axis=1)
    return idx, valid, overflow, jnp.max(deg)
