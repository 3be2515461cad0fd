"""The simulator's state, as frozen dataclass pytrees whose attributes state their shapes.

* :class:`World` — what a run reads and never changes (per-replica settings, schedule arrays,
  constants, the environment's and the failures' resolved arrays);
* :class:`SimState` — everything that changes from one tick to the next, in named parts:
  :class:`Motion`, :class:`Clock`, :class:`Memory` (the program's), :class:`Links` (the
  network) and :class:`Counters`; :func:`evolve` changes fields of several parts at once.

Both are JAX pytrees (every attribute a child), so a whole run is one ``lax.scan`` over a
:class:`SimState`. ``B`` replicas, ``N`` devices, ``K`` neighbour slots (self included), ``H``
ring slots (ticks of retention).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from ...core.state import Export, State
from ...engine.pytree import pytree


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
class Motion:
    """Where the devices are and how they move.

    Attributes:
        pos: ``(B, N, 3)`` true positions, m. vel: ``(B, N, 3)`` applied velocities, m/s.
        goal: ``(B, N, 3)`` the last (clamped) velocity goal, m/s.
        acts: name → ``(B, N, ...)`` the last actuator goals.
    """

    pos: Any
    vel: Any
    goal: Any
    acts: dict[str, Any]


@pytree
@dataclass(frozen=True)
class Clock:
    """When the devices run their rounds.

    Attributes:
        last: ``(B, N)`` time of each device's last round, s (``-inf``: none yet).
        rounds: ``(B, N)`` int64 rounds run so far.
        next: ``(B, N)`` time of each device's next round, s.
    """

    last: Any
    rounds: Any
    next: Any


@pytree
@dataclass(frozen=True)
class Memory:
    """What the program keeps, sends and outputs between rounds.

    Attributes:
        state: the program's state (path → :class:`~macroswarm.core.state.Kept`, leaves
            ``(B, N, ...)``).
        ring: path → :class:`~macroswarm.core.state.Sent` with a leading ``H`` axis (leaves
            ``(H, B, N, ...)``, mask ``(H, B, N)``): the exports in flight.
        out: name → ``(B, N, ...)`` the program's last committed named outputs.
    """

    state: State
    ring: Export
    out: dict[str, Any]


@pytree
@dataclass(frozen=True)
class Links:
    """This tick's network: who is alive and who hears whom.

    Attributes:
        alive: ``(B, N)`` devices not removed.
        idx, valid: ``(B, N, K)`` this tick's neighbour slots.
        edge: ``(B, N, K-1)`` int64 tick of the last arrival per edge slot.
        flat, fresh: ``(B, N, K-1)`` what each device reads of the ring this tick.
        overflow: ``(B,)`` the fixed-capacity search truncated something (JAX).
        maxdeg: the largest degree seen (scalar; trustworthy up to the first overflow).
        ranges: ``(B, N)`` every device's squared range for this tick's network, m²
            (``adaptive_range``; else the radio's, unused).
        words: ``(B, N, W)`` uint64, the neighbour bitmasks ``idx`` / ``valid`` were picked
            from (JAX dense search, inside a compiled chunk only; None elsewhere): the next
            tick compares its bitmasks with these rather than rebuilding them from the slots.
        kept: the ``"verlet"`` search's list kept over ticks
            (:class:`~macroswarm.sim.world.search.verlet.KeptList`; inside a compiled chunk
            only, None elsewhere: a chunk builds it at its first tick).
    """

    alive: Any
    idx: Any
    valid: Any
    edge: Any
    flat: Any
    fresh: Any
    overflow: Any
    maxdeg: Any
    ranges: Any
    words: Any = None
    kept: Any = None


@pytree
@dataclass(frozen=True)
class Counters:
    """What a run reports of its messages and goals.

    Attributes:
        sent, delivered: ``(B,)`` int64 messages sent / delivered so far.
        nonfinite: ``(B,)`` int64 NaN/inf velocity goals so far (zeroed, not applied).
        bad_tick: ``(B,)`` int64 the first tick with a NaN/inf goal (-1: none).
        bad: ``(B, N)`` the devices whose goal was NaN/inf at ``bad_tick``.
    """

    sent: Any
    delivered: Any
    nonfinite: Any
    bad_tick: Any
    bad: Any


@pytree
@dataclass(frozen=True)
class SimState:
    """The world between two ticks (after tick ``tick - 1``, with tick ``tick``'s network),
    in named parts.

    Attributes:
        tick: the number of ticks run (scalar int64); the time is ``tick · dt``.
        motion: positions, velocities, goals (:class:`Motion`).
        clock: rounds run and due (:class:`Clock`).
        memory: the program's state, exports in flight and outputs (:class:`Memory`).
        links: the network (:class:`Links`).
        counters: messages and non-finite goals (:class:`Counters`).
        env: the environment's state (name → array).
    """

    tick: Any
    motion: Motion
    clock: Clock
    memory: Memory
    links: Links
    counters: Counters
    env: dict[str, Any]

    def __getattr__(self, name: str) -> Any:
        part = PART_OF.get(name)
        if part is None:
            raise AttributeError(f"SimState has no attribute {name!r}")
        raise AttributeError(
            f"SimState keeps {name!r} in its {part!r} part: read state.{part}.{name} "
            f"(change it with evolve(state, {name}=...))"
        )


PARTS: dict[str, type] = {
    "motion": Motion,
    "clock": Clock,
    "memory": Memory,
    "links": Links,
    "counters": Counters,
}
"""The parts of a :class:`SimState`, by attribute name."""

PART_OF = {f.name: part for part, cls in PARTS.items() for f in fields(cls)}
"""A part's field → the part's attribute name (``"pos"`` → ``"motion"``)."""


def evolve(s: SimState, **changes: Any) -> SimState:
    """``s`` with the named fields of its parts changed, e.g. ``evolve(s, pos=p, idx=i)``
    (``tick`` and ``env`` are ``s``'s own).

    Raises:
        TypeError: a name that is no field of any part.
    """
    by_part: dict[str, dict[str, Any]] = {}
    own: dict[str, Any] = {}
    for name, value in changes.items():
        if name in ("tick", "env"):
            own[name] = value
        elif name in PART_OF:
            by_part.setdefault(PART_OF[name], {})[name] = value
        else:
            raise TypeError(
                f"evolve: {name!r} is not a field of a SimState part ({sorted(PART_OF)})"
            )
    for part, ch in by_part.items():
        own[part] = _replaced(getattr(s, part), ch)
    return _replaced(s, own)


def _replaced(obj: Any, changes: dict[str, Any]) -> Any:
    """``dataclasses.replace(obj, **changes)`` for these plain frozen dataclasses (no
    ``__post_init__``, no init-only fields) without calling ``__init__`` again: a copy of the
    instance's attributes with ``changes`` (a tick evolves its state several times)."""
    new = object.__new__(type(obj))
    new.__dict__.update(obj.__dict__)
    new.__dict__.update(changes)
    return new


def make_state(tick: Any, env: dict[str, Any], **fields_: Any) -> SimState:
    """A :class:`SimState` from the flat fields of its parts (every field given; ``words``
    and ``kept`` may be left out)."""
    parts = {
        part: cls(**{f.name: fields_.pop(f.name) for f in fields(cls) if f.name in fields_})
        for part, cls in PARTS.items()
    }
    if fields_:
        raise TypeError(f"make_state: {sorted(fields_)} are not fields of a SimState part")
    return SimState(tick=tick, env=env, **parts)
