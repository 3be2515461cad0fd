"""State over rounds: counters, edges of a condition, delays, first values, stability.

ScaFi ``StateManagement`` / Collektive names → here: ``roundCounter`` → :func:`round_counter`,
``goesUp`` / ``goesDown`` → :func:`goes_up` / :func:`goes_down`, ``delay`` → :func:`delay`,
``once`` → :func:`once`, ``stableFor`` → :func:`stable_for`. Each keeps its state in a
``rep``: inside a ``branch`` side or an ``align`` body it restarts when a device enters it.
"""

from __future__ import annotations

from ..core import Field, as_field, mux, rep
from ..core.types import FieldLike, Value


def round_counter() -> Field:
    """Rounds this device has run this code, 1 in the first (int64 ``(B, N)``)."""
    return rep(0, lambda n: n + 1)


def goes_up(condition: FieldLike) -> Field:
    """True in the round where ``condition`` becomes true (false the round before; a device's
    first round counts as "before" false). Boolean ``(B, N)``."""
    c = as_field(condition)
    previous = rep((False, False), lambda s: (c, s[0]))[1]
    return c & ~previous


def goes_down(condition: FieldLike) -> Field:
    """True in the round where ``condition`` becomes false after being true. ``(B, N)``."""
    c = as_field(condition)
    previous = rep((False, False), lambda s: (c, s[0]))[1]
    return ~c & previous


def delay(value: Value, default: Value) -> Value:
    """``value`` as it was in this device's previous round (``default`` in its first round).

    ``value`` and ``default``: the same structure and value shapes.
    """
    return rep((default, default), lambda s: (value, s[0]))[1]


def once(value: Value) -> Value:
    """``value`` as computed in this device's first round, kept ever after (ScaFi ``once``)."""
    return rep(value, lambda kept: kept)


def stable_for(value: FieldLike) -> Field:
    """Rounds for which ``value`` has not changed: 0 in the first round and in a round where it
    changes, then 1, 2, ... (int64 ``(B, N)``; vector values change if any component does)."""
    v = as_field(value)

    def step(s: tuple[Field, Field]) -> tuple[Field, Field]:
        old, n = s
        same = old == v
        if same.value_shape:
            same = same.map(lambda a: a.all(axis=tuple(range(2, a.ndim))))
        return (v, mux(same, n + 1, 0))

    return rep((v, -1), step)[1]  # -1: the first round counts as a change


__all__ = ["delay", "goes_down", "goes_up", "once", "round_counter", "stable_for"]
