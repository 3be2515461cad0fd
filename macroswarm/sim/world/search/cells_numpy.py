"""Exact unit-disk neighbours on numpy: a vectorised cell list (the ``"exact"`` method).

A device ``n`` is a neighbour of device ``j != n`` when their Euclidean distance is at most the
communication radius (inclusive test ``|p_j - p_n| <= radius``). The result uses the slot
layout of :mod:`macroswarm.sim.world.search`; its width ``K`` is ``1 + max degree`` (or a given
capacity), never truncated.
"""

from __future__ import annotations

import operator
from typing import Any

import numpy as np

__all__ = ["cell_list_neighbours", "check_capacity"]

# Cells are made slightly larger than the radius so that two points within ``radius`` of each
# other can never land two cells apart because of floating-point rounding in the cell computation.
_CELL_REL_MARGIN = 1e-9
_CELL_EPS_FACTOR = 8.0
_MAX_KEY = 2**62


# --------------------------------------------------------------------------------------------
# Input validation helpers
# --------------------------------------------------------------------------------------------


def check_capacity(capacity: Any, name: str = "capacity") -> int:
    """``capacity`` as an int ``>= 1`` (a ValueError naming ``name`` otherwise)."""
    if isinstance(capacity, bool):
        raise ValueError(f"{name} must be an integer >= 1, got {capacity!r}")
    try:
        cap = operator.index(capacity)
    except TypeError:
        raise ValueError(f"{name} must be an integer >= 1, got {capacity!r}") from None
    if cap < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {cap}")
    return cap


def _validate_inputs(
    positions: Any, radius: Any, active: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Normalise inputs to ``pos (B, N, 3) float64``, ``r (B,) float64``, ``act (B, N) bool``."""
    arr = np.asarray(positions)
    if arr.ndim not in (2, 3) or arr.shape[-1] != 3:
        raise ValueError(f"positions must have shape (B, N, 3) or (N, 3), got shape {arr.shape}")
    if np.iscomplexobj(arr) or not (
        np.issubdtype(arr.dtype, np.floating)
        or np.issubdtype(arr.dtype, np.integer)
        or arr.dtype == np.bool_
    ):
        raise ValueError(f"positions must be a real numeric array, got dtype {arr.dtype}")
    pos = arr.astype(np.float64, copy=False)
    if pos.ndim == 2:
        pos = pos[None]
    n_rep, n_dev, _ = pos.shape

    r_arr = np.asarray(radius)
    if np.iscomplexobj(r_arr) or not (
        np.issubdtype(r_arr.dtype, np.floating) or np.issubdtype(r_arr.dtype, np.integer)
    ):
        raise ValueError(f"radius must be a real number or a (B,) array, got {radius!r}")
    if r_arr.ndim == 0:
        r = np.full(n_rep, float(r_arr), dtype=np.float64)
    elif r_arr.shape == (n_rep,):
        r = r_arr.astype(np.float64)
    else:
        raise ValueError(
            f"radius must be a scalar or have shape (B,) = ({n_rep},), got shape {r_arr.shape}"
        )
    if not np.all(np.isfinite(r)) or np.any(r <= 0.0):
        raise ValueError(f"radius must be finite and > 0, got {radius!r}")

    if active is None:
        act = np.ones((n_rep, n_dev), dtype=bool)
    else:
        a = np.asarray(active)
        if a.dtype != np.bool_:
            raise ValueError(f"active must be a boolean array, got dtype {a.dtype}")
        if arr.ndim == 2 and a.shape == (n_dev,):
            a = a[None]
        if a.shape != (n_rep, n_dev):
            raise ValueError(
                f"active must have shape (B, N) = ({n_rep}, {n_dev}), got shape {a.shape}"
            )
        act = a

    if not np.all(np.isfinite(pos[act])):
        raise ValueError("positions of active devices must be finite (found NaN or inf)")
    return pos, r, act


def _squared_distance(delta: np.ndarray) -> np.ndarray:
    """``(dx*dx + dy*dy) + dz*dz`` over the last axis; shared so that all methods agree exactly."""
    return (delta[..., 0] * delta[..., 0] + delta[..., 1] * delta[..., 1]) + (
        delta[..., 2] * delta[..., 2]
    )


# --------------------------------------------------------------------------------------------
# Cell list (numpy)
# --------------------------------------------------------------------------------------------


def _axis_codes(u: np.ndarray) -> tuple[np.ndarray, int]:
    """Map integer cell coordinates to codes ``>= 1`` preserving adjacency, with a small range.

    Two occupied coordinates get codes differing by exactly 1 iff they differ by exactly 1, and
    codes ``c - 1`` / ``c + 1`` never alias an occupied coordinate that is not adjacent. Returns
    the codes and an exclusive upper bound ``R`` such that ``code + 1 < R``.
    """
    if u.size == 0:
        return u.astype(np.int64), 3
    lo = int(u.min())
    hi = int(u.max())
    if hi - lo <= 2 * u.size + 2:
        return u - lo + 1, hi - lo + 3
    uniq, inverse = np.unique(u, return_inverse=True)
    steps = np.where(np.diff(uniq) == 1, 1, 2)
    codes = np.concatenate([np.ones(1, dtype=np.int64), 1 + np.cumsum(steps)])
    return codes[inverse.reshape(-1)], int(codes[-1]) + 2


def _lookup(sorted_keys: np.ndarray, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position of each query in ``sorted_keys`` (unique) and whether it is present."""
    pos = np.searchsorted(sorted_keys, queries)
    np.minimum(pos, sorted_keys.size - 1, out=pos)
    return pos, sorted_keys[pos] == queries


def _cell_list_pairs(
    pos: np.ndarray, r: np.ndarray, act: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All ordered neighbour pairs as ``(g_i, j, d2)`` with ``g_i = b * N + i``, local ``j``
    and their squared distance."""
    n_rep, n_dev, _ = pos.shape
    sel = np.flatnonzero(act.reshape(-1))  # global ids of active devices, ascending
    empty = np.zeros(0, dtype=np.int64)
    if sel.size < 2:
        return empty, empty, np.zeros(0)
    p = pos.reshape(-1, 3)[sel]
    rep = sel // n_dev

    # Per-replica origin and extent over the active devices.
    big = np.where(act[..., None], pos, np.inf).min(axis=1)  # (B, 3)
    top = np.where(act[..., None], pos, -np.inf).max(axis=1)
    has = act.any(axis=1)
    lo = np.where(has[:, None], big, 0.0)
    span = np.where(has, (np.where(has[:, None], top, 0.0) - lo).max(axis=1), 0.0)
    side = r * (1.0 + _CELL_REL_MARGIN) + _CELL_EPS_FACTOR * np.finfo(np.float64).eps * span
    u = np.floor((p - lo[rep]) / side[rep][:, None]).astype(np.int64)  # (M, 3)

    cx, rx = _axis_codes(u[:, 0])
    cy, ry = _axis_codes(u[:, 1])
    cz, rz = _axis_codes(u[:, 2])
    three_d = bool(np.any(u[:, 2] != u[0, 2]))
    if n_rep * rx * ry >= _MAX_KEY:
        raise ValueError("too many cells for 64-bit cell keys; reduce N or increase the radius")
    kxy = (rep * rx + cx) * ry + cy
    if three_d:
        uxy = np.unique(kxy)
        if uxy.size * rz >= _MAX_KEY:
            raise ValueError("too many cells for 64-bit cell keys; reduce N or increase the radius")
        key = np.searchsorted(uxy, kxy) * rz + cz
    else:
        key = kxy

    order = np.argsort(key, kind="stable")
    skey = key[order]
    brk = np.flatnonzero(np.diff(skey)) + 1
    cell_start = np.concatenate([np.zeros(1, dtype=np.int64), brk])
    cell_count = np.diff(np.concatenate([cell_start, [skey.size]]))
    cell_keys = skey[cell_start]
    px, py, pz = (np.ascontiguousarray(p[:, a]) for a in range(3))
    z_varies = bool(np.any(pz != pz[0]))  # dz == 0 exactly otherwise, adding it is a no-op
    if np.all(r == r[0]):
        r2, r2_scalar = None, r[0] * r[0]
    else:
        r2, r2_scalar = (r * r)[rep], None

    # Half of the neighbouring cells (lexicographically positive offsets) plus the own cell;
    # each unordered pair is generated once and emitted in both directions.
    xy_offsets = [(0, 0), (0, 1), (1, -1), (1, 0), (1, 1)]
    out_i: list[np.ndarray] = []
    out_j: list[np.ndarray] = []
    out_d: list[np.ndarray] = []
    point_ids = np.arange(sel.size)
    for dx, dy in xy_offsets:
        qxy = kxy + dx * ry + dy
        if three_d:
            pxy, found_xy = _lookup(uxy, qxy)
            dzs = (0, 1) if (dx, dy) == (0, 0) else (-1, 0, 1)
            queries = [(pxy * rz + cz + dz, found_xy, dz == 0 and (dx, dy) == (0, 0)) for dz in dzs]
        else:
            queries = [(qxy, None, (dx, dy) == (0, 0))]
        for qkey, pre_found, same_cell in queries:
            ci, found = _lookup(cell_keys, qkey)
            if pre_found is not None:
                found &= pre_found
            cnt = np.where(found, cell_count[ci], 0)
            total = int(cnt.sum())
            if total == 0:
                continue
            first = np.cumsum(cnt) - cnt
            qi = np.repeat(point_ids, cnt)
            slot = np.arange(total) + np.repeat(cell_start[ci] - first, cnt)
            qj = order[slot]
            if same_cell:
                keep = qj > qi
                qi, qj = qi[keep], qj[keep]
            dx_ = px[qj] - px[qi]
            dy_ = py[qj] - py[qi]
            d2 = dx_ * dx_ + dy_ * dy_
            if z_varies:
                dz_ = pz[qj] - pz[qi]
                d2 = d2 + dz_ * dz_  # same operation order as _squared_distance
            keep = d2 <= (r2[qi] if r2 is not None else r2_scalar)
            out_i.append(qi[keep])
            out_j.append(qj[keep])
            out_d.append(d2[keep])
    if not out_i:
        return empty, empty, np.zeros(0)
    ai = np.concatenate(out_i)
    aj = np.concatenate(out_j)
    ad = np.concatenate(out_d)
    gi = np.concatenate([sel[ai], sel[aj]])
    gj = np.concatenate([sel[aj], sel[ai]])
    return gi, gj % n_dev, np.concatenate([ad, ad])


def _pack(
    gi: np.ndarray, j: np.ndarray, n_rep: int, n_dev: int, capacity: int | None
) -> tuple[np.ndarray, np.ndarray]:
    """Scatter ordered pairs into the ``(B, N, K)`` slot layout (pairs need not be sorted)."""
    total = n_rep * n_dev
    deg = np.bincount(gi, minlength=total) if total else np.zeros(0, dtype=np.int64)
    max_deg = int(deg.max()) if total else 0
    if capacity is None:
        k = 1 + max_deg
    else:
        k = capacity
        if max_deg > capacity - 1:
            worst = int(np.argmax(deg))
            raise ValueError(
                f"capacity={capacity} is too small: the max degree found is {max_deg} "
                f"(device {worst % n_dev} of replica {worst // n_dev}); slot 0 holds the device "
                f"itself, so use capacity >= {max_deg + 1}"
            )
    self_ids = np.tile(np.arange(n_dev, dtype=np.int64), n_rep)
    idx = np.repeat(self_ids[:, None], k, axis=1)
    valid = np.zeros((total, k), dtype=bool)
    valid[:, 0] = True
    if gi.size:
        if n_dev and total * n_dev < _MAX_KEY:
            skey = np.sort(gi * n_dev + j)
            gi, j = np.divmod(skey, n_dev)
        else:  # pragma: no cover - astronomically large swarms only
            o = np.lexsort((j, gi))
            gi, j = gi[o], j[o]
        start = np.cumsum(deg) - deg
        slot = np.arange(gi.size) - start[gi] + 1
        idx[gi, slot] = j
        valid[gi, slot] = True
    return idx.reshape(n_rep, n_dev, k), valid.reshape(n_rep, n_dev, k)


def cell_list_neighbours(
    positions: np.ndarray,
    radius: float | np.ndarray,
    *,
    capacity: int | None = None,
    active: np.ndarray | None = None,
    ranges: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact unit-disk neighbour lists with a vectorised cell list.

    Devices are binned into cells of side slightly above ``radius`` (2-D cells when all active
    devices share a z cell, 3-D otherwise), cell ids are offset per replica so that all replicas
    are processed at once, and candidate pairs from neighbouring cells are generated with
    ``np.repeat``/``cumsum`` and filtered by the inclusive distance test. Cost is
    ``O(N log N + N * c)`` per replica where ``c`` is the number of devices in the 3x3(x3) block
    around a device, i.e. ``O(N * K)`` for bounded density. There are no Python loops over
    devices or pairs.

    Args:
        positions: ``(B, N, 3)`` float array, or ``(N, 3)`` which is treated as ``B = 1`` (the
            outputs then still have a leading replica axis of size 1).
        radius: Communication radius, scalar or per replica with shape ``(B,)``; finite, ``> 0``.
        capacity: Number of slots ``K`` (``>= 1``). If ``None``, ``K = 1 + max degree`` over all
            replicas (at least 1).
        active: Optional ``(B, N)`` bool mask (``(N,)`` allowed for ``(N, 3)`` positions).
            Inactive devices have no neighbours and are nobody's neighbour; they still get slot
            0 = self. Their positions are ignored (they may be non-finite).
        ranges: ``(B, N)`` every device's squared range, m² (links need both within range,
            :mod:`.ranges`), or None (the unit disk of ``radius``).

    Returns:
        ``(idx, valid)``: ``idx`` is ``(B, N, K)`` int64 and ``valid`` is ``(B, N, K)`` bool.
        ``idx[b, n, 0] == n`` with ``valid[b, n, 0]`` True; slots ``1..`` hold the devices
        ``j != n`` with ``|p_j - p_n| <= radius[b]`` by ascending ``j``; unused slots have
        ``idx == n`` and ``valid == False``.

    Raises:
        ValueError: If positions do not have shape ``(B, N, 3)`` or ``(N, 3)``, contain
            non-finite values (for active devices), if ``radius`` is non-positive, non-finite
            or has the wrong shape, if ``active`` has the wrong shape or dtype, or if some
            device has more than ``capacity - 1`` neighbours.
    """
    cap = None if capacity is None else check_capacity(capacity)
    pos, r, act = _validate_inputs(positions, radius, active)
    n_rep, n_dev, _ = pos.shape
    gi, j, d2 = _cell_list_pairs(pos, r, act)
    if ranges is not None:
        rho2 = np.broadcast_to(np.asarray(ranges, float), (n_rep, n_dev)).reshape(-1)
        gi, j = _within_both_ranges(gi, j, d2, rho2, n_dev)
    return _pack(gi, j, n_rep, n_dev, cap)


def _within_both_ranges(
    gi: np.ndarray, j: np.ndarray, d2: np.ndarray, rho2: np.ndarray, n_dev: int
) -> tuple[np.ndarray, np.ndarray]:
    """Keep the ordered pairs ``(gi, j)`` (global ``gi = b·N + i``, squared distance ``d2``)
    within both devices' squared ranges ``rho2`` ``(B·N,)``."""
    gj = (gi // n_dev) * n_dev + j
    keep = d2 <= np.minimum(rho2[gi], rho2[gj])
    return gi[keep], j[keep]
