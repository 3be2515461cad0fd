"""Spreading: distances and values that flow outward from sources (self-stabilising).

ScaFi names: ``classicGradient`` → :func:`gradient_classic`, ``fastGradient`` / ``distanceTo``
→ :func:`gradient`, ``G`` (gradient-cast, share-based) → :func:`G`, ``G_along`` →
:func:`G_along`, ``broadcast`` → :func:`broadcast`, ``broadcastAlong`` → :func:`broadcast_along`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from ..core import Field, NbrField, NestedNeighbourFieldError, mux, nbr, nbr_range, rep, share
from ..core.tree import tree_map
from ..core.types import FieldLike, Value
from .distances import DistanceMetric


def metric_field(metric: DistanceMetric | None) -> NbrField:
    """The neighbour distances of ``metric`` (``nbr_range`` when None), ``(B, N, K)``."""
    return nbr_range() if metric is None else metric()


def gradient(source: FieldLike, metric: DistanceMetric | None = None) -> Field:
    """Distance to the nearest source along the network (ScaFi ``fastGradient``).

    ``share(+inf)``: 0 at sources, elsewhere the minimum over neighbours (self excluded) of
    their distance plus the metric. Self-stabilising; converges in diameter rounds.

    Args:
        source: boolean field ``(B, N)``.
        metric: zero-argument function returning the neighbour-distance field (default
            :func:`nbr_range`, metres).
    Returns:
        ``(B, N)`` float distances; +inf where no source is reachable.

    Example:
        >>> d = gradient(mid() == 0)
    """
    m = metric_field(metric)
    return share(np.inf, lambda d: mux(source, 0.0, (d + m).min(include_self=False)))


def gradient_classic(source: FieldLike, metric: DistanceMetric | None = None) -> Field:
    """The rep-based gradient (ScaFi ``classicGradient``): ``rep(+inf)`` of
    ``min(nbr(d) + metric)`` — one round slower per hop than :func:`gradient`."""
    m = metric_field(metric)
    return rep(np.inf, lambda d: mux(source, 0.0, (nbr(d) + m).min(include_self=False)))


def G(
    source: FieldLike,
    value: Value,
    acc: Callable[..., Value],
    metric: DistanceMetric | None = None,
    *,
    slotwise: tuple[NbrField, ...] | None = None,
) -> Value:
    """Gradient-cast (ScaFi ``G``, share-based): spread ``value`` from the nearest source,
    transforming it with ``acc`` hop by hop.

    Sources hold ``(0, value)``; other devices take the neighbour minimising
    ``d_nbr + metric`` and hold ``(that, acc(value_nbr))``; with no neighbour ``(+inf, value)``.

    Args:
        source: boolean field. value: the source's value (field, or tuple/dict of fields).
        acc: function of neighbour fields (the neighbours' values) → neighbour fields; e.g.
            ``lambda v: v + nbr_vector()`` accumulates hop vectors.
        slotwise: neighbour fields that ``acc`` reads besides the neighbours' values, for an
            ``acc`` that works slot by slot (arithmetic, ``mux``: no reduction over the
            neighbours). Given, ``acc(v, *slotwise)`` is applied to the chosen neighbour's
            values only (local fields): the same result, without computing ``acc`` at every
            one of the K slots; e.g. ``acc=lambda v, hop: v + hop,
            slotwise=(nbr_vector(),)``.
    Returns:
        The value received from the nearest source (same structure as ``value``).
    """
    m = metric_field(metric)

    def step(dv: Any) -> Any:
        d, v = dv
        key = d + m
        slot, empty = key.min_slot(include_self=False)
        best_d, best_v = key.at(slot), _chosen(v, slot, acc, slotwise)
        # no neighbour at all: (+inf, value), not the device's own previous pair (ScaFi's
        # minHoodSelector(...).getOrElse((inf, field)))
        best_d = mux(empty, np.inf, best_d)
        reached = best_d < np.inf
        return mux(source, (0.0, value), (best_d, mux(reached, best_v, value)))

    return share((np.inf, value), step)[1]


class Descent(NamedTuple):
    """The neighbour each device reads along a potential: where ``potential_nbr + metric`` is
    smallest, self excluded (:func:`descent`).

    Attributes:
        key: the neighbour field ``nbr(potential) + metric``.
        slot: ``(B, N)`` int, that neighbour's slot. empty: ``(B, N)`` bool, no neighbour.
        potential: the neighbour field ``nbr(potential)`` (what ``key`` was built from).
    """

    key: NbrField
    slot: Field
    empty: Field
    potential: NbrField

    def choice(self) -> tuple[Field, Field]:
        """``(slot, empty)`` in the alignment scope now current: the descent's own where it
        was made, chosen again among this scope's neighbours elsewhere (a ``branch`` side)."""
        if self.key.in_scope:
            return self.slot, self.empty
        return self.key.min_slot(include_self=False)


def descent(potential: FieldLike, metric: DistanceMetric | None = None) -> Descent:
    """Where each device reads along ``potential``: the choice :func:`G_along` makes.

    Several casts along the same potential and metric (a formation's hop vectors and its
    leader's broadcast) choose the same neighbour: pass one ``descent`` to each (their
    ``descent=``) and the choice is made, and the potential sent, once. Used in another
    alignment scope (inside a ``branch`` side), the choice is made again there, among the
    neighbours of that scope.

    Example:
        >>> d = descent(pot, hops)
        >>> rel = vector_to_leader(lead, hops, potential=pot, descent=d)
        >>> news = broadcast_along(pot, (heading, clock), hops, descent=d)
    """
    pot = nbr(potential)
    key = pot + metric_field(metric)
    slot, empty = key.min_slot(include_self=False)
    return Descent(key, slot, empty, pot)


def gradient_with_descent(
    source: FieldLike, metric: DistanceMetric | None = None
) -> tuple[Field, Descent]:
    """:func:`gradient` and its :func:`descent`, chosen in one pass over the neighbours.

    The gradient's ``share`` already holds what the neighbours sent (their potentials) and
    ranks them by ``potential_nbr + metric``: the neighbour it takes its minimum from is the
    one :func:`descent` would choose, so it is kept rather than chosen again (and the
    potential is not sent a second time).

    Returns:
        ``(potential, descent)``: the same ``(B, N)`` field as ``gradient(source, metric)``,
        and the same choice as ``descent(potential, metric)``.

    Example:
        >>> pot, along = gradient_with_descent(mid() == 0, hops)
        >>> news = broadcast_along(pot, heading, hops, descent=along)
    """
    m = metric_field(metric)
    kept: list[Descent] = []

    def step(d: NbrField) -> Field:
        key = d + m
        slot, empty = key.min_slot(include_self=False)
        kept.append(Descent(key, slot, empty, d))
        # the minimum, read as its two terms at the slot (the neighbour's potential from the
        # inbox): a take of ``key`` would make XLA write the received field whole for it
        best = d.at(slot) + m.at(slot)
        return mux(source, 0.0, mux(empty, np.inf, best))

    return share(np.inf, step), kept[-1]


_descent = descent  # for the functions whose ``descent`` parameter hides it


def G_along(
    potential: FieldLike,
    value: Value,
    acc: Callable[..., Value],
    metric: DistanceMetric | None = None,
    *,
    slotwise: tuple[NbrField, ...] | None = None,
    descent: Descent | None = None,
) -> Value:
    """Gradient-cast along an existing potential (ScaFi ``G_along``).

    Where ``potential == 0`` keep ``value``; elsewhere take ``acc`` of the value of the
    neighbour minimising ``potential_nbr + metric`` (self excluded), defaulting to ``value``.
    ``slotwise`` as in :func:`G`; ``descent``: that neighbour, already chosen for
    ``potential`` and ``metric`` (:func:`descent`).
    """
    along = _descent(potential, metric) if descent is None else descent

    def step(v: Any) -> Any:
        slot, empty = along.choice()
        return mux(potential == 0, value, mux(empty, value, _chosen(v, slot, acc, slotwise)))

    return share(value, step)


def _chosen(v: Any, slot: Field, acc: Callable[..., Value], slotwise: Any) -> Any:
    """``acc`` of the neighbours' values ``v`` (a tree of neighbour fields), at ``slot``: with
    ``slotwise``, ``acc`` runs on the slot's values only."""
    if slotwise is None:
        return _at(acc(v), slot)
    return acc(_at(v, slot), *(f.at(slot) for f in slotwise))


def _at(values: Any, slot: Field) -> Any:
    """Each neighbour field of ``values`` (a tree) at ``slot``."""

    def at(f: Any) -> Any:
        if not isinstance(f, NbrField):
            raise NestedNeighbourFieldError(
                "G / G_along's acc gives the neighbours' values, neighbour fields (the chosen "
                f"one's is read), got {type(f).__name__}: build it from its argument"
            )
        return f.at(slot)

    return tree_map(at, values)


def broadcast(source: FieldLike, value: Value, metric: DistanceMetric | None = None) -> Value:
    """Spread the nearest source's ``value`` everywhere (ScaFi ``broadcast``; G with identity)."""
    return G(source, value, lambda v: v, metric)


def broadcast_along(
    potential: FieldLike,
    value: Value,
    metric: DistanceMetric | None = None,
    *,
    descent: Descent | None = None,
) -> Value:
    """Spread ``value`` down an existing potential (ScaFi ``broadcastAlong``); ``descent`` as
    in :func:`G_along`."""
    return G_along(potential, value, lambda v: v, metric, descent=descent)


def distance_between(
    source: FieldLike, target: FieldLike, metric: DistanceMetric | None = None
) -> Field:
    """Distance from the nearest source to the nearest target, known everywhere
    (ScaFi ``distanceBetween``: broadcast of the gradient from targets)."""
    return broadcast(source, gradient(target, metric), metric)


__all__ = [
    "G",
    "G_along",
    "broadcast",
    "broadcast_along",
    "distance_between",
    "gradient",
    "gradient_classic",
    "gradient_with_descent",
    "tree_map",
]
