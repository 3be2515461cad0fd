"""Aggregate processes: a dynamic set of keyed computations that spread and end.

ScaFi ``sspawn`` / Collektive processes (``exchange``-based ``spawn``) → :func:`spawn`. A
process instance is identified by a non-negative integer key; a device runs instance ``k``
when it starts it (its ``new_keys`` holds ``k``), ran it in its previous round, or has a
neighbour that did. The process function returns ``(value, status)``: where ``status`` is
false the device leaves the instance (it no longer runs it nor passes it on); an instance ends
when every device has left it. Each instance is evaluated under ``align`` on its key, so its
neighbours, its state and its gradients are those of the devices running the same instance.

**Capacity.** Vectorised over a fixed number C of *slots* per device: key ``k`` lives in slot
``k mod C`` at every device, so neighbours running the same key use the same slot (the same
paths), and slot ``j`` is evaluated under ``align`` on the key it holds, so devices running
different keys with the same residue never see each other. Every round costs C evaluations of
the process, whatever the keys. A device that would need two different live keys in one slot
(its own and a neighbour's, two neighbours', or a new key) *overflows*: on numpy
:func:`spawn` raises :class:`SpawnCapacityError`; under JAX (values are not inspected), or
with ``on_overflow="flag"``, it keeps its own key, else the smallest, and sets
:attr:`Spawned.overflow`. :func:`run_growing`
reruns with the capacity doubled until nothing overflows, as the simulator regrows the
neighbour capacity (the overflowed run is discarded: results equal a run started with the
larger capacity). Keys ``0..C-1`` never collide: ``capacity = M`` for a known universe of M
keys. On the device runtime each device computes alone and cannot redo
its past: choose the capacity up front and use ``on_overflow="flag"``; slots and alignment are
the same there (key ``k`` in slot ``k mod C`` at every device).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import numpy as np

from ..core import Field, NbrField, align, as_field, rep, share
from ..core.slots import reduce
from ..core.types import FieldLike, Value

Process = Callable[[Field, Value], tuple[FieldLike, FieldLike]]
"""``(key field, args) -> (value, status)``: ``status`` boolean, false where the device leaves."""

T = TypeVar("T")


class SpawnCapacityError(ValueError):
    """A device needs two different live keys in one slot of :func:`spawn` (numpy)."""


class Spawned:
    """The instances a device runs: one entry per slot.

    Attributes:
        keys: ``(B, N, C)`` int64, the key in each slot (-1: none).
        present: ``(B, N, C)`` bool, ``keys >= 0``: the device runs the instance and stays.
        values: ``(B, N, C, ...)`` the instance's value there (meaningless where absent).
        overflow: ``(B, N)`` bool, true where the device has overflowed the capacity since it
            began evaluating this ``spawn`` (sticky; on numpy only with ``on_overflow="flag"``,
            else it raises).
    """

    __slots__ = ("keys", "present", "values", "overflow")

    def __init__(self, keys: Field, values: Field, overflow: Field) -> None:
        self.keys = keys
        self.present = keys >= 0
        self.values = values
        self.overflow = overflow

    @property
    def capacity(self) -> int:
        """C, the number of slots."""
        return int(self.keys.data.shape[2])

    def get(self, key: FieldLike) -> tuple[Field, Field]:
        """``(present, value)`` of instance ``key`` (an int or an int field ``(B, N)``)."""
        k = as_field(key)
        xp = k.xp
        c = self.capacity
        idx = (k.data % c)[:, :, None]
        held = xp.take_along_axis(self.keys.data, idx, axis=2)[:, :, 0]
        vd = self.values.data
        v = xp.take_along_axis(vd, idx.reshape(idx.shape + (1,) * (vd.ndim - 3)), axis=2)
        return Field((held == k.data) & (k.data >= 0)), Field(v[:, :, 0])


def spawn(
    process: Process,
    new_keys: FieldLike,
    args: Value,
    capacity: int | None = None,
    *,
    on_overflow: str = "raise",
) -> Spawned:
    """Run a dynamic set of process instances (ScaFi ``sspawn``, Collektive processes).

    Args:
        process: ``(key, args) -> (value, status)``; ``key`` is an int64 field ``(B, N)``
            holding the instance's key (the same at every device running it); ``value`` one
            field whose value shape does not depend on the key (stack several into a vector).
        new_keys: int field ``(B, N)``: the key (>= 0) of an instance this device starts this
            round, or -1 for none.
        args: passed to every instance.
        capacity: C, the slots per device (>= 1): key ``k`` uses slot ``k mod C``.
        on_overflow: ``"raise"``: on numpy, raise :class:`SpawnCapacityError` (JAX cannot
            and flags); ``"flag"``: on both backends keep the device's own key (else the
            smallest) and set :attr:`Spawned.overflow` — what a real device, which cannot
            redo its past, should use.
    Returns:
        A :class:`Spawned`: per slot, the key, presence and value; :meth:`Spawned.get` looks
        a key up. With keys below C, slot ``k`` is key ``k`` (``present[..., k]``).
    Raises:
        SpawnCapacityError: on numpy with ``on_overflow="raise"``, where a device overflows.

    Example:
        >>> starts = mux(goes_up(sense("alarm")), mid(), -1)
        >>> rescue = spawn(lambda k, _: (gradient(mid() == k), gradient(mid() == k) < 50.0),
        ...                starts, None, capacity=4)
    """
    if capacity is None:
        raise ValueError("spawn: give capacity (the slots per device), e.g. capacity=8")
    c_in = capacity
    if isinstance(c_in, bool) or not isinstance(c_in, int | np.integer) or c_in < 1:
        raise ValueError(f"spawn: capacity must be an integer >= 1, got {c_in!r}")
    c = int(c_in)
    if on_overflow not in ("raise", "flag"):
        raise ValueError(f"spawn: on_overflow must be 'raise' or 'flag', got {on_overflow!r}")
    start = as_field(new_keys)
    if not isinstance(start, Field) or start.value_shape != () or start.dtype.kind not in "iu":
        got = (
            f"{start.dtype.name} values of shape {start.value_shape}"
            if isinstance(start, Field)
            else repr(new_keys)
        )
        raise ValueError(
            f"spawn: new_keys must be one integer key per device (-1 for none), got {got}"
        )
    start = start.astype(np.int64)
    if isinstance(start.data, np.ndarray) and (start.data < -1).any():
        bad = int(start.data[start.data < -1][0])
        raise ValueError(f"spawn: key {bad} is negative; keys are >= 0 (-1: start none)")
    xp = start.xp
    slots = xp.arange(c, dtype=np.int64)
    results: list[tuple[list[FieldLike], Field]] = []

    def step(held: NbrField) -> Field:
        d, m = held.data, held.mask  # (B, N, K, C) keys, (B, N, K) aligned slots
        live = (d >= 0) & m[:, :, :, None]
        s = start.data[:, :, None]
        new = xp.where((s >= 0) & (s % c == slots), s, -1)  # (B, N, C)
        big = np.iinfo(np.int64).max
        lo = xp.minimum(reduce(xp, "min", xp.where(live, d, big)), xp.where(new >= 0, new, big))
        hi = xp.maximum(reduce(xp, "max", xp.where(live, d, -1)), new)
        wanted = lo < big
        clash = wanted & (hi != lo)  # two different live keys for one slot
        own = d[:, :, 0]
        chosen = xp.where(own >= 0, own, xp.where(wanted, lo, -1))
        if on_overflow == "raise" and isinstance(clash, np.ndarray) and clash.any():
            b, i, j = (int(a[0]) for a in np.nonzero(clash))
            raise SpawnCapacityError(
                f"spawn: capacity {c} is too small: device {i} (replica {b}) needs keys "
                f"{int(lo[b, i, j])} and {int(hi[b, i, j])} in slot {j} (key mod {c}); raise "
                "capacity, or run with run_growing(...) to double it until it fits"
            )
        values: list[FieldLike] = []
        keep = []
        for j in range(c):
            key = Field(chosen[:, :, j])
            value, status = align(key, lambda k: process(k, args))
            values.append(value)
            keep.append((as_field(status) & (key >= 0)).data)
        stays = xp.stack(keep, axis=-1)
        results.append((values, Field(clash.any(axis=-1))))
        return Field(xp.where(stays, chosen, -1))

    keys = share(np.full(c, -1, dtype=np.int64), step)
    values, clash_now = results[-1]
    overflow = rep(False, lambda o: o | clash_now)
    stacked = Field(xp.stack([as_field(v).data for v in values], axis=2))
    return Spawned(keys, stacked, overflow)


def run_growing(
    run: Callable[[int], T],
    capacity: int,
    overflowed: Callable[[T], bool],
    *,
    limit: int = 1 << 16,
) -> tuple[T, int]:
    """Run with a :func:`spawn` capacity that doubles until nothing overflows.

    Args:
        run: ``run(c)`` runs the whole program with spawn capacity ``c`` and returns its
            result (e.g. ``lambda c: net.run(make_program(c), 50, backend="jax")``).
        capacity: the first capacity to try (>= 1).
        overflowed: ``overflowed(result)`` true where the run overflowed (JAX: read a
            :attr:`Spawned.overflow` the program returns; numpy raises instead).
        limit: the largest capacity to try.
    Returns:
        ``(result, c)``: the first run that did not overflow and its capacity.
    """
    if isinstance(capacity, bool) or not isinstance(capacity, int | np.integer) or capacity < 1:
        raise ValueError(f"run_growing: capacity must be an integer >= 1, got {capacity!r}")
    c = int(capacity)
    if limit < c:
        raise ValueError(f"run_growing: limit {limit} is below the first capacity {c}")
    while True:
        try:
            result = run(c)
            if not overflowed(result):
                return result, c
        except SpawnCapacityError:
            pass
        if 2 * c > limit:
            raise SpawnCapacityError(f"spawn still overflows at capacity {c} (limit {limit})")
        c *= 2


__all__ = ["Process", "SpawnCapacityError", "Spawned", "run_growing", "spawn"]
