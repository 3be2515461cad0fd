"""When devices run their rounds: the one schedule type of every runner.

Time advances in ticks of ``dt`` seconds. A device *fires* (runs a round) in a tick or not; a
device that does not fire keeps its state, its export and its outputs. Kinds:

* ``Schedule.sync(rate)``: every device at ``0, 1/rate, 2/rate, ...`` s (at most one round
  per tick, so a rate above ``1/dt`` is refused);
* ``Schedule.periodic(rate)``: every device every ``1/rate`` s from its own phase, uniform in
  ``[0, 1/rate)`` (counter-based: a hash of the replica seed and the device id);
* ``Schedule.poisson(rate)``: exponential inter-round times of mean ``1/rate`` s (counter-based
  draws keyed by seed, tick and device). Two events in one tick are served in consecutive
  ticks, so keep ``rate · dt`` well below 1;
* ``Schedule.bernoulli(p)``: each device fires in each tick with probability ``p``
  (counter-based: seed, tick, device) — ScaFi's random asynchronous rounds;
* ``Schedule.explicit(mask)``: a ``(ticks, B, N)`` boolean firing mask, row ``i`` for the
  ``i``-th tick of the run.

``until`` stops a device's rounds (a time in seconds, one for all or per device ``(N,)`` /
``(B, N)``): it then neither computes nor sends, but stays in the world.

A runner resolves a schedule once (:meth:`Schedule.resolve`) and asks every tick who fires
(:func:`first_round`, :func:`advance`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.random import stable_hash, uniform
from ..files import jsonable
from .checks import finite_float, per_device, per_replica

KINDS = ("sync", "periodic", "poisson", "bernoulli", "explicit")
_PHASE = stable_hash("rounds.phase")
_POISSON = stable_hash("rounds.poisson")
_BERNOULLI = stable_hash("schedule")


@dataclass(frozen=True)
class Schedule:
    """A round schedule (see the module docstring).

    Attributes:
        kind: one of ``"sync"``, ``"periodic"``, ``"poisson"``, ``"bernoulli"``,
            ``"explicit"``.
        rate: rounds per second (a number or one per replica; sync, periodic, poisson).
        until: time after which a device stops running rounds, s (None: never).
        p: firing probability per tick (bernoulli).
        mask: ``(ticks, B, N)`` firing mask (explicit).
    """

    kind: str = "sync"
    rate: Any = 1.0
    until: Any = None
    p: float = 0.5
    mask: Any = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"schedule kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if self.kind == "bernoulli":
            p = finite_float(self.p, "fire probability p")
            if not 0.0 < p <= 1.0:
                raise ValueError(f"the fire probability p must be in (0, 1], got {self.p}")
        if self.kind == "explicit":
            m = np.asarray(self.mask)
            if m.ndim != 3 or m.dtype != bool:
                raise ValueError(
                    "an explicit schedule needs a (ticks, B, N) boolean firing mask, got "
                    f"{'dtype ' + str(m.dtype) if m.ndim == 3 else 'shape ' + str(m.shape)}"
                )

    @classmethod
    def sync(cls, rate: Any = 1.0, until: Any = None) -> Schedule:
        """Every device at ``0, 1/rate, 2/rate, ...`` s."""
        return cls("sync", rate, until)

    @classmethod
    def periodic(cls, rate: Any = 1.0, until: Any = None) -> Schedule:
        """Every device every ``1/rate`` s from a random phase of its own."""
        return cls("periodic", rate, until)

    @classmethod
    def poisson(cls, rate: Any = 1.0, until: Any = None) -> Schedule:
        """Exponential inter-round times with mean ``1/rate`` s."""
        return cls("poisson", rate, until)

    @classmethod
    def bernoulli(cls, p: float = 0.5, until: Any = None) -> Schedule:
        """Each device fires in each tick with probability ``p``."""
        return cls("bernoulli", 1.0, until, p=p)

    @classmethod
    def explicit(cls, mask: Any, until: Any = None) -> Schedule:
        """Device ``n`` of replica ``b`` fires in tick ``i`` where ``mask[i, b, n]``."""
        return cls("explicit", 1.0, until, mask=np.asarray(mask))

    def resolve(self, b: int, n: int, dt: float, ticks: int | None = None) -> Resolved:
        """The per-replica arrays of this schedule for ``B`` replicas of ``N`` devices.

        Args:
            b, n: replicas and devices.
            dt: the tick, s.
            ticks: the run's length in ticks (checked against an explicit mask), if known.
        """
        if self.kind in ("bernoulli", "explicit"):
            period = np.full(b, float(dt))
        else:
            rate = per_replica(self.rate, b, "schedule rate", low=0.0, strict_low=True, unit="Hz")
            if np.any(rate * dt > 1.0 + 1e-9):
                raise ValueError(
                    f"schedule rate {rate.max():g} Hz is above one round per tick (dt = {dt:g} "
                    f"s); use a smaller dt (at most {1.0 / rate.max():g} s) or a lower rate"
                )
            period = 1.0 / rate
        until = (
            np.full((b, n), np.inf)
            if self.until is None
            else per_device(self.until, b, n, "schedule until")
        )
        if np.isnan(until).any():
            raise ValueError("schedule until must be a time in seconds (not NaN)")
        mask = None
        if self.kind == "explicit":
            mask = np.asarray(self.mask, dtype=bool)
            want = (mask.shape[0] if ticks is None else ticks, b, n)
            if mask.shape != want:
                raise ValueError(
                    f"an explicit schedule needs shape (ticks, B, N) = {want}, got {mask.shape}"
                )
        return Resolved(self.kind, period, until, float(self.p), mask)

    def all_fire(self, resolved: Resolved, dt: float, duration: float) -> bool:
        """Whether every device fires in every tick of a run of ``duration`` s (the commit
        then needs no per-device selection)."""
        return (
            self.kind == "sync"
            and bool(np.all(resolved.period <= dt * (1 + 1e-9)))
            and bool(np.all(resolved.until >= duration))
        )

    def config(self, resolved: Resolved) -> dict[str, Any]:
        """A JSON-able description of the resolved schedule."""
        until = resolved.until
        u: Any = None if np.all(np.isinf(until)) else until
        if u is not None and np.all(until == until.flat[0]):
            u = float(until.flat[0])
        out: dict[str, Any] = {"kind": self.kind}
        if self.kind in ("sync", "periodic", "poisson"):
            out["rate"] = 1.0 / resolved.period
        if self.kind == "bernoulli":
            out["p"] = resolved.p
        if self.kind == "explicit":
            out["mask_shape"] = list(resolved.mask.shape)
        out["until"] = u
        return jsonable(out)


@dataclass(frozen=True, eq=False)
class Resolved:
    """A schedule resolved for ``B`` replicas of ``N`` devices.

    Attributes:
        kind: the schedule's kind.
        period: ``(B,)`` seconds between rounds (``dt`` for bernoulli and explicit).
        until: ``(B, N)`` time after which a device stops, s.
        p: the firing probability (bernoulli).
        mask: ``(ticks, B, N)`` the firing mask (explicit), else None.
    """

    kind: str
    period: np.ndarray
    until: np.ndarray
    p: float
    mask: np.ndarray | None


def first_round(xp: Any, kind: str, seeds: Any, ids: Any, period: Any) -> tuple[Any, Any]:
    """``(next_time, phase)``, both ``(B, N)`` s, before the first tick."""
    p = period[:, None]
    if kind == "periodic":
        phase = uniform(xp, seeds, 0, _PHASE, ids) * p
        return phase, phase
    if kind == "poisson":
        u = uniform(xp, seeds, -1, _POISSON, ids)
        return -xp.log1p(-u) * p, xp.zeros(ids.shape)
    z = xp.zeros(ids.shape)
    return z, z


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
    *,
    p: float = 0.5,
    mask: Any = None,
    index: Any = None,
) -> tuple[Any, Any]:
    """``(due, next_time')``: devices whose round falls in tick ``tick`` and the time of their
    following round (``(B, N)``).

    Args:
        p: the firing probability (bernoulli). mask: the ``(ticks, B, N)`` firing mask and
            index: the row of this tick in it (explicit; default ``tick``).
    """
    t_end = (tick + 1) * dt - 1e-9 * dt
    if kind == "bernoulli":
        due = uniform(xp, seeds, tick, _BERNOULLI, ids) < p
        return due, xp.zeros(ids.shape) + t_end
    if kind == "explicit":
        due = mask[tick if index is None else index]
        return due, xp.zeros(ids.shape) + t_end
    due = next_time < t_end
    pp = period[:, None]
    if kind == "poisson":
        u = uniform(xp, seeds, tick, _POISSON, ids)
        later = next_time - xp.log1p(-u) * pp
    else:
        later = phase + pp * (xp.floor((t_end - phase) / pp) + 1.0)
    return due, xp.where(due, later, next_time)
