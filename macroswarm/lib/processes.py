"""Aggregate processes: a dynamic set of keyed computations that spread and end.

ScaFi ``sspawn`` / Collektive processes (``exchange``-based ``spawn``) → :func:`spawn`. A
process instance is identified by a key; a device runs instance ``k`` when it starts it (its
``new_keys`` holds ``k``), ran it in its previous round, or has a neighbour that did. The
process function returns ``(value, status)``: where ``status`` is false the device leaves the
instance (it no longer runs it nor passes it on); an instance ends when every device has left
it. Each instance is evaluated under ``align`` on its key, so its neighbours, its state and
its gradients are those of the devices running the same instance.

Vectorised over a fixed universe of ``n_keys`` keys ``0..n_keys-1``: every round evaluates the
process ``n_keys`` times (once per key, for the whole swarm), and a key outside the universe
is refused on numpy (dropped under JAX, where values are not inspected). Choose ``n_keys`` as
the number of instances that may ever exist at once (e.g. one per possible initiator).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..core import Field, align, as_field, mux, share
from ..core.types import FieldLike, Value
from ..core.values import NbrField
from .idmap import IdMap

Process = Callable[[Field, Value], tuple[FieldLike, FieldLike]]
"""``(key field, args) -> (value, status)``: ``status`` boolean, false where the device leaves."""


def spawn(process: Process, new_keys: FieldLike, args: Value, n_keys: int) -> IdMap:
    """Run a dynamic set of process instances (ScaFi ``sspawn``).

    Args:
        process: ``(key, args) -> (value, status)``; ``key`` is an int64 field ``(B, N)``
            holding the instance's key (the same at every device running it); ``value`` one
            field whose value shape does not depend on the key (stack several into a vector).
        new_keys: int field ``(B, N)``: the key of an instance this device starts this round,
            or -1 for none.
        args: passed to every instance.
        n_keys: the size M of the key universe (keys ``0..M-1``).
    Returns:
        An :class:`IdMap` over the M keys: ``present`` ``(B, N, M)`` where this device runs
        the instance and stays in it, ``values`` ``(B, N, M, ...)`` its value there.

    Example:
        >>> starts = mux(goes_up(sense("alarm")), mid(), -1)
        >>> rescue = spawn(lambda k, _: (gradient(mid() == k), gradient(mid() == k) < 50.0),
        ...                starts, None, n_keys=49)
    """
    m = int(n_keys)
    if m < 1:
        raise ValueError(f"spawn: n_keys must be >= 1, got {n_keys}")
    start = as_field(new_keys)
    if not isinstance(start, Field) or start.value_shape != () or start.dtype.kind not in "iu":
        raise ValueError("spawn: new_keys must be one integer key per device (-1 for none)")
    if isinstance(start.data, np.ndarray) and ((start.data >= m) | (start.data < -1)).any():
        bad = int(start.data[(start.data >= m) | (start.data < -1)][0])
        raise ValueError(f"spawn: key {bad} outside the key universe -1, 0..{m - 1}; raise n_keys")
    results: list[tuple[list[FieldLike], list[Field]]] = []

    def step(running: NbrField) -> Field:
        candidate = running.any(include_self=True) | start.map(
            lambda s: s[..., None] == np.arange(m)
        )
        values: list[FieldLike] = []
        stays: list[Field] = []
        for k in range(m):
            here = candidate[k]
            value, status = align(mux(here, k, -1), lambda key: process(key, args))
            values.append(value)
            stays.append(as_field(status) & here)
        results.append((values, stays))
        xp = start.xp
        return Field(xp.stack([s.data for s in stays], axis=-1))

    present = share(np.zeros(m, dtype=bool), step)
    values, _ = results[-1]
    xp = start.xp
    return IdMap(present, Field(xp.stack([as_field(v).data for v in values], axis=2)))


__all__ = ["Process", "spawn"]
