"""When devices run their rounds: synchronous, periodic with a random phase, or Poisson.

Time advances in ticks of ``dt`` seconds. Each device has a next round time; it *fires* in the
tick ``[t, t + dt)`` that contains it (at most once per tick, so a rate above ``1/dt`` is refused).
A device that does not fire keeps its state, its export and its actuation goal.

* ``Rounds.sync(rate)``: every device at ``0, 1/rate, 2/rate, ...``;
* ``Rounds.periodic(rate)``: every device every ``1/rate`` s from its own phase, uniform in
  ``[0, 1/rate)`` (counter-based: a hash of the replica seed and the device id);
* ``Rounds.poisson(rate)``: exponential inter-round times of mean ``1/rate`` (counter-based
  draws keyed by seed, tick and device). Two events in one tick are served in consecutive
  ticks, so keep ``rate · dt`` well below 1 for Poisson rounds.

``until`` stops a device's rounds (a time in seconds, one for all or per device ``(N,)`` /
``(B, N)``): it then neither computes nor sends, but stays in the world.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.random import stable_hash, uniform
from ..files import jsonable
from ._checks import per_device, per_replica

KINDS = ("sync", "periodic", "poisson")
_PHASE = stable_hash("rounds.phase")
_POISSON = stable_hash("rounds.poisson")


@dataclass(frozen=True)
class Rounds:
    """A round schedule (see the module docstring).

    Attributes:
        kind: ``"sync"``, ``"periodic"`` or ``"poisson"``.
        rate: rounds per second (a number or one per replica).
        until: time after which a device stops running rounds (None: never).
    """

    kind: str = "sync"
    rate: Any = 1.0
    until: Any = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"rounds kind must be one of {', '.join(KINDS)}, got {self.kind!r}")

    @classmethod
    def sync(cls, rate: Any = 1.0, until: Any = None) -> Rounds:
        """Every device at ``0, 1/rate, 2/rate, ...`` s."""
        return cls("sync", rate, until)

    @classmethod
    def periodic(cls, rate: Any = 1.0, until: Any = None) -> Rounds:
        """Every device every ``1/rate`` s from a random phase of its own."""
        return cls("periodic", rate, until)

    @classmethod
    def poisson(cls, rate: Any = 1.0, until: Any = None) -> Rounds:
        """Exponential inter-round times with mean ``1/rate`` s."""
        return cls("poisson", rate, until)

    def resolve(self, b: int, n: int, dt: float) -> dict[str, np.ndarray]:
        """Per-replica arrays: ``period`` ``(B,)`` s and ``until`` ``(B, N)`` s."""
        rate = per_replica(self.rate, b, "rounds rate", low=0.0, strict_low=True, unit="Hz")
        if np.any(rate * dt > 1.0 + 1e-9):
            raise ValueError(
                f"rounds rate {rate.max():g} Hz is above one round per tick (dt = {dt:g} s); "
                f"use a smaller dt (at most {1.0 / rate.max():g} s) or a lower rate"
            )
        until = (
            np.full((b, n), np.inf)
            if self.until is None
            else per_device(self.until, b, n, "rounds until")
        )
        if np.isnan(until).any():
            raise ValueError("rounds until must be a time in seconds (not NaN)")
        return {"period": 1.0 / rate, "until": until}

    def config(self, resolved: dict[str, np.ndarray]) -> dict[str, Any]:
        until = resolved["until"]
        u: Any = None if np.all(np.isinf(until)) else until
        if u is not None and np.all(until == until.flat[0]):
            u = float(until.flat[0])
        return jsonable({"kind": self.kind, "rate": 1.0 / resolved["period"], "until": u})


def first_round(xp: Any, kind: str, seeds: Any, ids: Any, period: Any) -> tuple[Any, Any]:
    """``(next_time, phase)``, both ``(B, N)`` s, before the first tick."""
    p = period[:, None]
    if kind == "sync":
        z = xp.zeros(ids.shape)
        return z, z
    if kind == "periodic":
        phase = uniform(xp, seeds, 0, _PHASE, ids) * p
        return phase, phase
    u = uniform(xp, seeds, -1, _POISSON, ids)
    return -xp.log1p(-u) * p, xp.zeros(ids.shape)


def advance(
    xp: Any,
    kind: str,
    next_time: Any,
    phase: Any,
    tick: Any,
    dt: float,
    seeds: Any,
    ids: Any,
    period: Any,
) -> tuple[Any, Any]:
    """``(due, next_time')``: devices whose round falls in tick ``tick`` and the time of their
    following round (``(B, N)``)."""
    t_end = (tick + 1) * dt - 1e-9 * dt
    due = next_time < t_end
    p = period[:, None]
    if kind == "poisson":
        u = uniform(xp, seeds, tick, _POISSON, ids)
        later = next_time - xp.log1p(-u) * p
    else:
        later = phase + p * (xp.floor((t_end - phase) / p) + 1.0)
    return due, xp.where(due, later, next_time)
