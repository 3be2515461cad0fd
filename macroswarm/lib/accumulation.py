"""Accumulation: collect values toward a source down a potential (ScaFi ``C``, collect-cast).

A device's parent is its neighbour with the smallest potential, when that is smaller than its
own. ``C`` shares a partial aggregate: each device combines its ``local`` value with the
aggregates of the neighbours whose parent it is. At the source, the result aggregates the whole
tree. Self-stabilising when the potential is.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..core import Field, NbrField, as_field, mid, mux, nbr, share
from ..core.tree import flatten, unflatten
from ..core.types import FieldLike, Value
from .idmap import IdMap, or_over
from .spreading import Descent

Reducer = Callable[[Value, Value], Value]
"""A collection's reducer: ``(local value, neighbour field of contributions) -> value``."""


def _named(name: str) -> Reducer:
    def sum_(local: Any, nf: NbrField) -> Any:
        return local + nf.sum(include_self=False)

    def min_(local: Any, nf: NbrField) -> Any:
        return _minimum(local, nf.min(include_self=False))

    def max_(local: Any, nf: NbrField) -> Any:
        return _maximum(local, nf.max(include_self=False))

    def or_(local: Any, nf: NbrField) -> Any:
        return local | nf.any(include_self=False)

    def and_(local: Any, nf: NbrField) -> Any:
        return local & nf.all(include_self=False)

    def bits_(local: Any, nf: NbrField) -> Any:
        return local | or_over(nf)

    table = {"sum": sum_, "min": min_, "max": max_, "or": or_, "and": and_, "bits": bits_}
    if name not in table and name != "union":
        raise ValueError(
            f"unknown reducer {name!r}; choose one of sum, min, max, or, and, bits, union, or "
            "pass a function (local, neighbour_field) -> value"
        )
    return table.get(name)  # type: ignore[return-value]


def _minimum(a: Any, b: Any) -> Any:
    return mux(a <= b, a, b)


def _maximum(a: Any, b: Any) -> Any:
    return mux(a >= b, a, b)


_NULLS = {
    "sum": 0,
    "min": np.inf,
    "max": -np.inf,
    "or": False,
    "and": True,
    "bits": np.uint64(0),
}


def find_parent(potential: FieldLike, descent: Descent | None = None) -> Field:
    """The id of the neighbour with the smallest potential if smaller than mine, else -1
    (ScaFi ``findParent``), ``(B, N)`` int.

    With ``descent`` (:func:`~macroswarm.lib.descent` of ``potential``), the neighbour it
    chose, if its potential is smaller than mine: the tree a broadcast along the descent
    reads, so a collection and a broadcast share one tree and one choice. For a hop-count
    metric (:func:`~macroswarm.lib.hops`) that is the same parent as without it.
    """
    if descent is None:
        pot = nbr(potential)
        best, pid = pot.min_select((pot, nbr(mid())), include_self=False)
        return mux(best < potential, pid, -1)
    return parent_along(potential, descent)[0]


def parent_along(potential: FieldLike, descent: Descent) -> tuple[Field, Field]:
    """:func:`find_parent` with a ``descent``, and the parent's slot: ``(parent, slot)``,
    ``(B, N)`` int each (−1 and 0 where the descent's neighbour is not below me)."""
    if not isinstance(descent, Descent):
        raise TypeError(
            "find_parent / C: descent must be a Descent (lib.descent(potential, metric) or "
            f"lib.gradient_with_descent(source, metric)), got {type(descent).__name__}"
        )
    slot, empty = descent.choice()
    below = ~empty & (descent.potential.at(slot) < potential)
    return mux(below, nbr(mid()).at(slot), -1), mux(below, slot, 0)


def C(
    potential: FieldLike,
    acc: str | Reducer,
    local: Value,
    null: Value = None,
    *,
    descent: Descent | None = None,
) -> Value:
    """Collect-cast (ScaFi ``C``): aggregate ``local`` values toward the potential's minimum.

    Args:
        potential: number field, e.g. ``gradient(source)``.
        acc: a reducer name — ``"sum"``, ``"min"``, ``"max"``, ``"or"``, ``"and"``, ``"bits"``
            (bitwise or of uint64 words: a union of packed id sets, see
            :func:`~macroswarm.lib.idmap.pack_ids`), ``"union"`` (of :class:`IdMap` values) —
            or a function ``(local, contributions) -> value`` where ``contributions`` is the
            neighbour field of the children's aggregates (``null`` at neighbours that are not
            my children).
        local: this device's contribution (field or tuple of fields; an IdMap for union).
        null: the neutral value (default: the reducer's identity).
        descent: collect along this :func:`~macroswarm.lib.descent` of ``potential`` (the
            parents :func:`find_parent` gives with it); None: each device's neighbour of
            smallest potential, as ScaFi.
    Returns:
        The partial aggregate; at the source, the aggregate of everything that reaches it.

    Example:
        >>> size = C(gradient(src), "sum", 1.0)        # at the source: devices in the tree
    """
    if isinstance(acc, str):
        if acc == "union":
            return _collect_union(potential, local, descent)
        fn = _named(acc)
        null = _NULLS[acc] if null is None else null
    else:
        fn = acc
        if null is None:
            raise ValueError("C with a custom reducer needs an explicit null value")
    parent = find_parent(potential, descent)

    def step(v: Any) -> Any:
        mine = nbr(parent) == mid()
        contrib = mux(mine, v, null)
        return fn(local, contrib)

    return share(local, step)


def C_multipath(potential: FieldLike, local: FieldLike) -> Field:
    """Multi-path sum toward the potential's minimum (the weighted multi-path ``C`` of
    Collektive's ``convergeCast`` variants, with equal weights).

    Every device splits its partial sum equally among *all* its neighbours of smaller
    potential (not one parent), so a failed link loses only a share of a subtree and sums are
    steadier while devices move. ``share(local)``: ``local + Σ v_j / parents_j`` over the
    neighbours ``j`` of larger potential. Mass is conserved where potentials strictly decrease
    toward the source: build the potential on :func:`~macroswarm.lib.hops` where devices may
    be co-located (equal potentials send nothing to each other).

    Args:
        potential: number field, e.g. ``gradient(source, hops)``.
        local: number field ``(B, N)`` (or a constant), this device's contribution.
    Returns:
        ``(B, N)`` float partial sums; at the source, the total of its region.
    """
    pot = nbr(potential)
    parents = mux(pot < potential, 1, 0).sum(include_self=False)
    loc = as_field(local) * 1.0

    def step(v: NbrField) -> Field:
        from_child = (pot > potential) & (nbr(parents) > 0)
        share_of = mux(from_child, v / mux(nbr(parents) > 0, nbr(parents), 1), 0.0)
        return loc + share_of.sum(include_self=False)

    return share(loc, step)


def _collect_union(potential: FieldLike, local: IdMap, descent: Descent | None) -> IdMap:
    if not isinstance(local, IdMap):
        raise TypeError("C(..., 'union', local) needs an IdMap local value (see lib.idmap)")
    parent = find_parent(potential, descent)

    def step(v: Any) -> Any:
        present, values = v
        mine = nbr(parent) == mid()
        ok = present & mine.map(lambda m: m[..., None])
        got = IdMap.union_of(ok, values)
        merged = IdMap(local.present, local.values).merge(got)
        return (merged.present, merged.values)

    present, values = share((local.present, local.values), step)
    return IdMap(present, values)


__all__ = ["C", "C_multipath", "find_parent", "flatten", "unflatten"]
