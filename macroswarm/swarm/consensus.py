"""Consensus (MacroSwarm ``ConsensusLib``): agree on one of several options.

The swarm consensus of Zheng & Li (Swarm Intelligence, 2023). Every device keeps a
probability vector over the options. Each round it *exhibits* a decision — the one-hot of its
arg-max, scaled by its certainty ``1 / (H + 1)`` (``H`` the base-2 entropy of its vector) —
and adds to its vector the decisions its neighbours exhibited, each weighted by the
neighbour's importance; then it renormalises. Certain devices persuade, uncertain ones
listen; a heavily weighted device (a leader) brings the swarm to its choice.

Paper / ScaFi name → Python: ``consensus(preferences, neighbourhoodWeight)`` →
:func:`consensus_with_preferences` (alias :func:`consensus`); ``consensusOn`` →
:func:`consensus_on` (random initial preferences).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..core import Field, mid, nbr, random_uniform, rep

FLOOR = 1e-7
"""Probabilities below this are raised to it (as the reference does), so none is ever 0."""


def _softmax(p: Field) -> Field:
    xp = p.xp

    def f(a: Any) -> Any:
        e = xp.exp(a - a.max(axis=-1, keepdims=True))
        return e / e.sum(axis=-1, keepdims=True)

    return p.map(f)


def _weights(importance: Any) -> Field:
    ids = mid()
    w = importance(ids) if callable(importance) else importance
    if isinstance(w, Field):
        return w.astype(np.float64)
    return Field(ids.xp.zeros(ids.data.shape) + ids.xp.asarray(w, dtype=np.float64))


def certainty(p: Any) -> Any:
    """A device's certainty ``1 / (H + 1)``, ``H`` the base-2 entropy of its vector ``p``.

    Args:
        p: probability field ``(B, N, C)``.
    Returns:
        Number field ``(B, N)`` in ``(0, 1]`` (1 for a one-hot vector).

    Example:
        >>> p = consensus_state(prefs)
        >>> sure = certainty(p) > 0.9
    """
    xp = p.xp
    return p.map(lambda a: 1.0 / (1.0 - (a * xp.log2(xp.maximum(a, 1e-300))).sum(axis=-1)))


def consensus_state(preferences: Any, importance: Callable[[Any], Any] | Any = 1.0) -> Field:
    """The probability vectors of :func:`consensus_with_preferences`, ``(B, N, C)``.

    Same arguments; returns the whole distribution instead of its arg-max.

    Example:
        >>> p = consensus_state(random_uniform(shape=(4,)))
        >>> confidence = p.map(lambda a: a.max(axis=-1))
    """
    ids = mid()
    xp = ids.xp
    pref = preferences if isinstance(preferences, Field) else None
    if pref is None:
        a = xp.asarray(np.asarray(preferences, dtype=np.float64))
        if a.ndim == 1:
            a = xp.broadcast_to(a, ids.data.shape + a.shape)
        elif a.ndim == 2:
            a = xp.broadcast_to(a, ids.data.shape[:1] + a.shape)
        pref = Field(a)
    if len(pref.value_shape) != 1:
        raise ValueError(
            f"consensus needs one preference vector per device, value shape (C,); got "
            f"{pref.value_shape}"
        )
    w = _weights(importance)

    def step(p: Field) -> Field:
        n_opt = p.value_shape[0]
        best = p.map(lambda a: a.argmax(axis=-1))
        one_hot = best.map(lambda b: (b[..., None] == xp.arange(n_opt)).astype(np.float64))
        exhibited = one_hot * (certainty(p) * w)
        got = nbr(exhibited)
        has = got.count(include_self=False) > 0
        total = got.sum(include_self=False)
        q = p + total
        q = q.map(lambda a: a / a.sum(axis=-1, keepdims=True))
        q = q.map(lambda a: xp.maximum(a, FLOOR))
        keep = has.map(lambda h: h[..., None])
        return Field(xp.where(keep.data, q.data, p.data))

    return rep(_softmax(pref), step)


def consensus_with_preferences(
    preferences: Any, importance: Callable[[Any], Any] | Any = 1.0
) -> Field:
    """Agree on an option given each device's preferences (MacroSwarm ``consensus``).

    ``rep`` of a probability vector, initially ``softmax(preferences)``. Each round: add the
    sum over neighbours (self excluded) of their exhibited decision (one-hot of their arg-max
    × certainty ``1/(H+1)``) weighted by their importance; renormalise; raise values below
    1e-7 to 1e-7. With no neighbours the vector is kept.

    Args:
        preferences: field ``(B, N, C)`` of scores over ``C`` options, or a constant: ``(C,)``
            for all devices, ``(N, C)`` per device.
        importance: a device's weight in its neighbours' update: a function of the id field
            (``lambda i: mux(i == 0, 1.0, 0.01)``, the reference's ``ID => Double``), a number
            field ``(B, N)``, or a number.
    Returns:
        Int field ``(B, N)``: the index of the option each device currently prefers.

    Example:
        >>> prefs = mux(mid() == 0, one_hot_of_3, random_uniform(shape=(10,)))
        >>> choice = consensus_with_preferences(prefs, lambda i: mux(i == 0, 1.0, 0.01))
    """
    return consensus_state(preferences, importance).map(lambda a: a.argmax(axis=-1))


consensus = consensus_with_preferences
"""The paper's name for :func:`consensus_with_preferences`."""


def consensus_on(n_choices: int, importance: Callable[[Any], Any] | Any = 1.0) -> Field:
    """Agree on one of ``n_choices`` options from random preferences (``consensusOn``).

    Each device draws its preferences once, uniform in [0, 1), when it starts the block.

    Args:
        n_choices: number of options (>= 1).
        importance: as in :func:`consensus_with_preferences`.
    Returns:
        Int field ``(B, N)`` in ``0..n_choices-1``.

    Example:
        >>> direction = consensus_on(8)
        >>> v = from_angle(direction * (2 * np.pi / 8))
    """
    n = int(n_choices)
    if n < 1:
        raise ValueError(f"consensus_on: n_choices must be >= 1, got {n_choices}")
    prefs = rep(random_uniform(shape=(n,)), lambda p: p)
    return consensus_with_preferences(prefs, importance)


__all__ = [
    "FLOOR",
    "certainty",
    "consensus",
    "consensus_on",
    "consensus_state",
    "consensus_with_preferences",
]
