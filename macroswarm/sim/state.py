"""The simulator's state, as frozen dataclass pytrees whose attributes state their shapes.

* :class:`World` — what a run reads and never changes (per-replica settings, schedule arrays,
  constants, the environment's and the failures' resolved arrays);
* :class:`SimState` — everything that changes from one tick to the next.

Both are JAX pytrees (every attribute a child), so a whole run is one ``lax.scan`` over a
:class:`SimState`. ``B`` replicas, ``N`` devices, ``K`` neighbour slots (self included), ``H``
ring slots (ticks of retention).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..engine.pytree import pytree


@pytree
@dataclass(frozen=True)
class World:
    """The inputs of a run (static over the run).

    Attributes:
        ids: ``(B, N)`` int64 device ids.
        seeds: ``(B,)`` uint64 replica seeds.
        radius: ``(B,)`` communication range, m.
        max_speed: ``(B,)`` m/s.
        loss: ``(B,)`` probability that one delivery is lost.
        noise: ``(B,)`` σ of the position perception, m.
        max_age: ``(B,)`` int64 retention in ticks.
        period: ``(B,)`` s between rounds. until: ``(B, N)`` s. phase: ``(B, N)`` s.
        next0: ``(B, N)`` time of each device's first round, s.
        axes: ``(3,)`` 1 for the axes that move (z is 0 for a planar swarm).
        consts: name → ``(B, N, ...)`` constant sensors and parameters.
        env: the environment's resolved arrays (name → array).
        fail: the failures' stacked arrays (``removed`` ``(E, B, N)``, ``at``/``back``
            ``(E, B)``), or None.
        mask: ``(ticks, B, N)`` an explicit schedule's firing mask, or None.
    """

    ids: Any
    seeds: Any
    radius: Any
    max_speed: Any
    loss: Any
    noise: Any
    max_age: Any
    period: Any
    until: Any
    phase: Any
    next0: Any
    axes: Any
    consts: dict[str, Any]
    env: dict[str, Any]
    fail: Any
    mask: Any


@pytree
@dataclass(frozen=True)
class SimState:
    """The world between two ticks (after tick ``tick - 1``, with tick ``tick``'s network).

    Attributes:
        tick: the number of ticks run (scalar int64); the time is ``tick · dt``.
        pos: ``(B, N, 3)`` true positions, m. vel: ``(B, N, 3)`` applied velocities, m/s.
        goal: ``(B, N, 3)`` the last (clamped) velocity goal, m/s.
        acts: name → ``(B, N, ...)`` the last actuator goals.
        last: ``(B, N)`` time of each device's last round, s (``-inf``: none yet).
        rounds: ``(B, N)`` int64 rounds run so far.
        next: ``(B, N)`` time of each device's next round, s.
        state: the program's state (path → ``{"alive", "v"[, "sig"]}``, ``(B, N, ...)``).
        ring: path → (leaves ``(H, B, N, ...)``, mask ``(H, B, N)``): the exports in flight.
        out: name → ``(B, N, ...)`` the program's last committed named outputs.
        idx, valid: ``(B, N, K)`` this tick's neighbour slots.
        edge: ``(B, N, K-1)`` int64 tick of the last arrival per edge slot.
        flat, fresh: ``(B, N, K-1)`` what each device reads of the ring this tick.
        alive: ``(B, N)`` devices not removed.
        env: the environment's state (name → array).
        sent, delivered: ``(B,)`` int64 messages sent / delivered so far.
        nonfinite: ``(B,)`` int64 NaN/inf velocity goals so far (zeroed, not applied).
        bad_tick: ``(B,)`` int64 the first tick with a NaN/inf goal (-1: none).
        bad: ``(B, N)`` the devices whose goal was NaN/inf at ``bad_tick``.
        overflow: ``(B,)`` the fixed-capacity search truncated something (JAX).
        maxdeg: the largest degree seen (scalar; trustworthy up to the first overflow).
        ranges: ``(B, N)`` every device's squared range for this tick's network, m²
            (``adaptive_range``; else the radio's, unused).
        words: ``(B, N, W)`` uint64, the neighbour bitmasks ``idx`` / ``valid`` were picked
            from (JAX dense search, inside a compiled chunk only; None elsewhere): the next
            tick compares its bitmasks with these rather than rebuilding them from the slots.
    """

    tick: Any
    pos: Any
    vel: Any
    goal: Any
    acts: dict[str, Any]
    last: Any
    rounds: Any
    next: Any
    state: Any
    ring: Any
    out: dict[str, Any]
    idx: Any
    valid: Any
    edge: Any
    flat: Any
    fresh: Any
    alive: Any
    env: dict[str, Any]
    sent: Any
    delivered: Any
    nonfinite: Any
    bad_tick: Any
    bad: Any
    overflow: Any
    maxdeg: Any
    ranges: Any
    words: Any = None
