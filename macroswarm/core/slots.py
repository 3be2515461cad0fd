"""Reductions over the neighbour-slot axis (axis 2 of ``(B, N, K, ...)``).

numpy reduces a short axis slowly when it is not the outermost one (folding ``np.minimum`` over
the slot slices is much faster than ``min`` over a short axis; timings: bench/results/), so on
numpy the slots are folded slice by slice — K whole-swarm ufunc calls, vectorised over every
device. On JAX, XLA fuses the plain axis reduction.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .backend import take_along

_UFUNC = {
    "min": np.minimum,
    "max": np.maximum,
    "sum": np.add,
    "any": np.logical_or,
    "all": np.logical_and,
}


def reduce(xp: Any, kind: str, data: Any) -> Any:
    """Reduce ``data`` ``(B, N, K, ...)`` over axis 2 with min / max / sum / any / all."""
    k = data.shape[2]
    if k == 0 and kind in ("min", "max"):
        # no slot at all (e.g. without self in a network with no edges): the identity, as
        # for an all-masked neighbourhood (numpy / JAX min and max have none of their own)
        return xp.full(data.shape[:2] + data.shape[3:], identity(kind, data.dtype), data.dtype)
    if xp is not np or k == 0:
        return getattr(xp, kind)(data, axis=2)
    f = _UFUNC[kind]
    fast = _reduce_exact(f, kind, data)
    if fast is not None:
        return fast
    return _reduce_slots(f, kind, data)


def _reduce_exact(f: Any, kind: str, data: Any) -> Any:
    """:func:`reduce` on numpy as one ufunc reduction where the result cannot depend on the
    order of the slots: min / max / any / all and integer sums (exact), and a float min / max
    unless a result is zero or NaN (which zero's sign, which NaN, could depend on the order);
    None otherwise (a float sum is summed slot by slot, in slot order)."""
    kd = data.dtype.kind
    if kind in ("min", "max"):
        if kd in "biu":
            return f.reduce(data, axis=2)
        if kd == "f":
            out = f.reduce(data, axis=2)
            if not (out == 0).any() and not np.isnan(out).any():
                return out
        return None
    if kind == "sum":
        if kd in "iu":
            return np.add.reduce(data, axis=2, dtype=data.dtype)
        if kd == "b":
            return np.add.reduce(data, axis=2, dtype=int)
        return None
    if kd == "b":  # any / all of booleans
        return f.reduce(data, axis=2)
    return None


def _reduce_slots(f: Any, kind: str, data: Any) -> Any:
    """:func:`reduce` on numpy slot by slot, in slot order (one whole-swarm ufunc call each)."""
    k = data.shape[2]
    acc = data[:, :, 0].copy() if kind != "sum" or data.dtype != bool else data[:, :, 0].astype(int)
    for j in range(1, k):
        f(acc, data[:, :, j], out=acc)
    return acc


def identity(kind: str, dtype: Any) -> Any:
    """Identity of min / max for ``dtype``: +-inf, the integer bounds, True / False."""
    dt = np.dtype(dtype)
    if dt.kind == "f":
        return np.inf if kind == "min" else -np.inf
    if dt.kind == "b":
        return kind == "min"
    info = np.iinfo(dt)
    return info.max if kind == "min" else info.min


def take(xp: Any, data: Any, index: Any) -> Any:
    """``data[b, n, index[b, n]]`` for ``data`` ``(B, N, K, ...)`` and ``index`` ``(B, N)``."""
    b, n = data.shape[:2]
    if xp is np:
        return data[np.arange(b)[:, None], np.arange(n)[None, :], index]
    # one gather along the slot axis: XLA fuses it with the producer of ``data`` (often itself
    # a gather from the inbox), touching one slot per device, where a chain of K selects
    # touches every slot.
    idx = index.reshape(index.shape + (1,) * (data.ndim - 2))
    return take_along(xp, data, idx, axis=2)[:, :, 0]


def select(xp: Any, key: Any, mask: Any, largest: bool) -> tuple[Any, Any]:
    """Slot index of the first valid slot with the smallest (largest) key, and emptiness.

    The slots are taken in runs of ``_RUN``: each run a chain (a slot wins where it is valid
    and its run has none yet, or where it is strictly better), the runs merged in slot order
    the same way. Without NaN keys that is the first valid extreme slot; a NaN key wins only
    as the first valid slot of its run and never loses to a later one. Both backends run
    the same steps, so they agree on NaN keys too.

    Args:
        key: ``(B, N, K)`` numbers. mask: ``(B, N, K)`` valid slots.
    Returns:
        ``(index (B, N) int, empty (B, N) bool)``; index is 0 where no slot is valid.
    """
    k = key.shape[2]
    if k == 0:  # no slot at all: empty everywhere
        return xp.zeros(key.shape[:2], dtype=np.int64), xp.ones(key.shape[:2], dtype=bool)
    if xp is np:
        fast = _select_numpy(key, mask, largest)
        if fast is not None:
            return fast
    chain = _chain_numpy if xp is np else _chain_jax
    runs = [chain(xp, key, mask, lo, min(lo + _RUN, k), largest) for lo in range(0, k, _RUN)]
    best, idx, found = runs[0]
    for b2, i2, f2 in runs[1:]:
        better = (b2 > best) if largest else (b2 < best)
        take = f2 & (~found | better)
        best = xp.where(take, b2, best)
        idx = xp.where(take, i2, idx)
        found = found | f2
    return idx, ~found


# Slots per run: each run is a chain of selects that depend on the one before (latency-bound
# on CPU, one element at a time); runs are independent, so the CPU overlaps them (the run
# length was chosen by timing JAX on CPU; see bench/results/).
_RUN = 8


def _chain_jax(xp: Any, key: Any, mask: Any, lo: int, hi: int, largest: bool) -> tuple:
    """``(best, idx, found)`` ``(B, N)`` of slots ``lo..hi-1``, unrolled: XLA fuses the chain
    into one pass (on CPU, rather than an axis reduction and an argmin-style search)."""
    best, found = key[:, :, lo], mask[:, :, lo]
    idx = xp.full(found.shape, lo, dtype=np.int64)
    for j in range(lo + 1, hi):
        kj = key[:, :, j]
        better = (kj > best) if largest else (kj < best)
        take = mask[:, :, j] & (~found | better)
        best = xp.where(take, kj, best)
        idx = xp.where(take, j, idx)
        found = found | mask[:, :, j]
    return best, idx, found


def _select_numpy(key: Any, mask: Any, largest: bool) -> tuple[Any, Any] | None:
    """:func:`select` on numpy as a few whole-swarm reductions over the slots, or None where a
    key is NaN (then the chains decide, whose NaN rule depends on the runs).

    The chains compare the keys as float64 (``best`` is a float copy), so this does too: the
    first valid slot whose float key equals the valid slots' extreme is the chains' winner.
    """
    keyf = key.astype(float)
    if np.isnan(keyf).any():
        return None
    if largest:
        ext = np.where(mask, keyf, -np.inf).max(axis=2)
    else:
        ext = np.where(mask, keyf, np.inf).min(axis=2)
    hit = mask & (keyf == ext[:, :, None])
    return hit.argmax(axis=2).astype(np.int64, copy=False), ~mask.any(axis=2)


def _chain_numpy(xp: Any, key: Any, mask: Any, lo: int, hi: int, largest: bool) -> tuple:
    """:func:`_chain_jax` on numpy, in place (one whole-swarm ufunc call per slot and step)."""
    best = key[:, :, lo].astype(float, copy=True)
    found = mask[:, :, lo].copy()
    idx = np.full(found.shape, lo, dtype=np.int64)
    for j in range(lo + 1, hi):
        kj = key[:, :, j]
        better = (kj > best) if largest else (kj < best)
        take = mask[:, :, j] & (~found | better)
        np.copyto(best, kj, where=take)
        np.copyto(idx, j, where=take)
        found |= mask[:, :, j]
    return best, idx, found
