"""What a round keeps and what it sends, per construct path: named pytrees.

A round (:func:`macroswarm.core.round.evaluate`) returns its state as a dict ``path ->``
:class:`Kept` (what a ``rep`` / ``share`` keeps for the next round) and its export as a dict
``path ->`` :class:`Sent` (what a ``share`` / ``nbr`` sends to the neighbours). Both are
:class:`~typing.NamedTuple`\\ s, so they are JAX pytrees as they are (a None field is an empty
subtree): a state can be a ``jax.lax.scan`` carry, jitted and differentiated through.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple, TypeAlias

from .types import Array


class Kept(NamedTuple):
    """What one path keeps between rounds, for ``B`` replicas × ``N`` devices.

    Attributes:
        alive: ``(B, N)`` bool, true where the value was stored (the device was in the path's
            domain in its last round); elsewhere the next round starts from the init.
        v: the value's leaves, each ``(B, N, ...)``.
        sig: ``(B, N)`` uint64 hash of the enclosing ``align`` keys when the value was stored
            (it is restored only under the same keys), or None outside every ``align``.
    """

    alive: Array
    v: tuple[Array, ...]
    sig: Array | None = None


class Sent(NamedTuple):
    """What one path exports to the neighbours in a round.

    Attributes:
        leaves: the value's leaves, each ``(B, N, ...)``.
        mask: ``(B, N)`` bool, the devices that exported the path (its domain).

    A ring of the last ``H`` ticks' exports (:func:`macroswarm.engine.inbox.empty_ring`) holds
    one of these per path with a leading ``H`` axis: leaves ``(H, B, N, ...)``, mask
    ``(H, B, N)``.
    """

    leaves: tuple[Array, ...]
    mask: Array


State: TypeAlias = dict[str, Kept]
"""A program's state: construct path -> :class:`Kept`."""

Export: TypeAlias = dict[str, Sent]
"""A program's export: construct path -> :class:`Sent`."""


def map_kept(fn: Callable[..., Any], state: State, *rest: State) -> State:
    """``fn`` applied leaf by leaf to states of the same paths (a None ``sig`` stays None)."""
    out = {}
    for p, e in state.items():
        others = [r[p] for r in rest]
        out[p] = Kept(
            fn(e.alive, *[o.alive for o in others]),
            tuple(fn(*xs) for xs in zip(e.v, *[o.v for o in others], strict=True)),
            None if e.sig is None else fn(e.sig, *[o.sig for o in others]),
        )
    return out


__all__ = ["Export", "Kept", "Sent", "State", "map_kept"]
