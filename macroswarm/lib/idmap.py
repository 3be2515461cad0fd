"""Maps keyed by device id, dense: ``present (B, N, M)`` bool and ``values (B, N, M, ...)``.

What ``C`` collects in formShape (id → relative position). O(M) per device, so O(N²) per
replica: use replicas (the B axis) for many swarms, not very large N.
"""

from __future__ import annotations

import numpy as np

from ..core import Field, NbrField, as_field, mid
from ..core.backend import take_along
from ..core.slots import reduce
from ..core.types import FieldLike


class IdMap:
    """A map device id → value as two local fields (``present``, ``values``)."""

    __slots__ = ("present", "values")

    def __init__(self, present: Field, values: Field) -> None:
        self.present = present
        self.values = values

    @staticmethod
    def single(n_ids: int, value: FieldLike, key: Field | None = None) -> IdMap:
        """The map ``{key: value}`` at every device (``key`` defaults to ``mid()``).

        Args:
            n_ids: number of possible ids M (ids are 0..M-1).
            value: field ``(B, N, ...)``.
        """
        k = mid() if key is None else key
        xp = k.xp
        ids = xp.arange(n_ids)
        present = k.map(lambda a: a[..., None] == ids)
        v = as_field(value)
        vals = v.map(lambda a: xp.broadcast_to(a[:, :, None], a.shape[:2] + (n_ids,) + a.shape[2:]))
        return IdMap(present, vals)

    def merge(self, other: IdMap) -> IdMap:
        """Union; where both have an id, this map's value wins."""
        p = self.present | other.present
        sel = self.present.map(lambda a: a.reshape(a.shape + (1,) * (self.values.data.ndim - 3)))
        return IdMap(p, Field(sel.xp.where(sel.data, self.values.data, other.values.data)))

    @staticmethod
    def union_of(present: NbrField, values: NbrField) -> IdMap:
        """Union over the neighbour slots (self excluded) of maps held as neighbour fields;
        where several have an id, the lowest slot wins."""
        xp = present.xp
        p = present.data[:, :, 1:] & present.mask[:, :, 1:, None]  # (restricted to the scope)
        kk = p.shape[2]
        vd = values.data[:, :, 1:]
        if kk == 0:  # no neighbour slot: nothing received
            return IdMap(Field(p.any(axis=2)), Field(values.data[:, :, 0]))
        # the first slot holding each id, as a plain min over slot numbers (an argmax is a
        # variadic reduction, measured 2x slower on XLA CPU); int32 halves the traffic
        slot = xp.arange(kk, dtype=np.int32).reshape(1, 1, kk, 1)
        first = reduce(xp, "min", xp.where(p, slot, np.int32(kk)))  # (B, N, M); kk = none
        k = xp.minimum(first, kk - 1)
        idx = k[:, :, None].reshape(k.shape[:2] + (1,) + k.shape[2:] + (1,) * (vd.ndim - 4))
        picked = take_along(xp, vd, idx, axis=2)[:, :, 0]
        return IdMap(Field(first < kk), Field(picked))

    def get(self, key: FieldLike) -> tuple[Field, Field]:
        """``(present, value)`` at the given id field."""
        xp = self.present.xp
        kk = (
            key.data
            if isinstance(key, Field)
            else xp.broadcast_to(xp.asarray(key), self.present.data.shape[:2])
        )
        idx = kk[:, :, None]
        p = xp.take_along_axis(self.present.data, idx, axis=2)[:, :, 0]
        vd = self.values.data
        v = xp.take_along_axis(vd, idx.reshape(idx.shape + (1,) * (vd.ndim - 3)), axis=2)[:, :, 0]
        return Field(p), Field(v)
