"""Neighbourhood reductions by name, with and without the device itself.

ScaFi / Collektive names → here: ``anyHood`` / ``anyHoodPlus`` → :func:`any_hood`,
``everyHood`` / ``everyHoodPlus`` → :func:`every_hood`, ``unionHood`` / ``unionHoodPlus`` →
:func:`union_hood`, ``mergeHood`` / ``mergeHoodPlus`` → :func:`merge_hood`. ``include_self``
chooses the ``...Plus`` (False) or plain (True) form. A set over a known universe of M
elements (ids ``0..M-1``) is a boolean vector ``(B, N, M)``; a map keyed by id is a
:class:`~macroswarm.lib.IdMap`.
"""

from __future__ import annotations

from ..core import Field, NbrField, nbr
from ..core.slots import reduce
from ..core.types import FieldLike
from .idmap import IdMap


def any_hood(condition: FieldLike, include_self: bool = False) -> Field:
    """True where ``condition`` holds at some neighbour (or at me, with ``include_self``)."""
    return nbr(condition).any(include_self=include_self)


def every_hood(condition: FieldLike, include_self: bool = False) -> Field:
    """True where ``condition`` holds at every neighbour (true with no neighbour)."""
    return nbr(condition).all(include_self=include_self)


def union_hood(members: FieldLike, include_self: bool = True) -> Field:
    """The union of the neighbours' sets: ``members`` boolean ``(B, N, M)`` (element ``m`` in
    my set); returns ``(B, N, M)``, empty (all false) with no neighbour and no self."""
    nf = nbr(members)
    if not isinstance(nf, NbrField) or len(nf.value_shape) != 1 or nf.dtype != bool:
        raise ValueError(
            "union_hood needs a boolean set field of value shape (M,), e.g. "
            "mid().map(lambda a: a[..., None] == np.arange(M))"
        )
    d = nf.data if include_self else nf.data[:, :, 1:]
    m = nf.mask if include_self else nf.mask[:, :, 1:]
    return Field(reduce(nf.xp, "any", d & m[..., None]))


def merge_hood(local: IdMap, include_self: bool = True) -> IdMap:
    """The merge of the neighbours' maps keyed by id: where several hold an id, my own value
    wins (with ``include_self``), then the lowest neighbour slot (lowest device id)."""
    present, values = nbr((local.present, local.values))
    merged = IdMap.union_of(present, values)
    return IdMap(local.present, local.values).merge(merged) if include_self else merged


__all__ = ["any_hood", "every_hood", "merge_hood", "union_hood"]
