"""A run's starting point: what the program's first round says (:class:`Structure`) and the
state before the first tick (:func:`initial_state`).

Discovery evaluates the program once on numpy zeros (abstractly on JAX): its state, its export,
its outputs and what it senses, with their shapes and dtypes. The first state is then built
from those shapes, with the first tick's network from the exact numpy search padded to the
neighbour capacity (the same slots as the JAX search, which holds them in ascending id order
too).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from dataclasses import replace as dc_replace
from typing import Any

import numpy as np

from ...core.round import discover
from ...core.state import Export, State, map_kept
from ...core.tree import tree_map
from ...engine import inbox
from ...engine.platform import split_outputs
from ..world import kinematics, search
from ..world.search.ranges import settled_ranges
from . import tick
from .state import Clock, Counters, Links, Memory, Motion, SimState, World, evolve, make_state


@dataclass(frozen=True)
class Structure:
    """What the first round says about a program (numpy arrays, nothing alive).

    Attributes:
        state: the program's state (path → :class:`~macroswarm.core.state.Kept`, leaves
            ``(B, N, ...)``).
        export: path → :class:`~macroswarm.core.state.Sent` (value leaves ``(B, N, ...)``,
            mask ``(B, N)``).
        acts: actuator name → ``(B, N, ...)``. others: named output → ``(B, N, ...)``.
        sensors: sensor name → (shape, dtype) of what a round senses.
        env_state: the environment's initial state.
    """

    state: State
    export: Export
    acts: dict[str, Any]
    others: dict[str, Any]
    sensors: dict[str, tuple[tuple[int, ...], Any]]
    env_state: dict[str, Any]

    def recordable(self, b: int, n: int) -> tuple[dict[str, tuple[tuple, Any]], set[str]]:
        """``(name → (per-device shape, dtype), sensor names)`` of every value a run can
        sample: the runner's own, the actuators, the named outputs and per-device sensors."""
        known: dict[str, tuple[tuple[int, ...], Any]] = {}
        for name in ("velocity", "goal"):
            known[name] = ((3,), np.dtype(np.float64))
        known["fired"] = ((), np.dtype(bool))
        known["alive"] = ((), np.dtype(bool))
        known["rounds"] = ((), np.dtype(np.int64))
        known["neighbours"] = ((), np.dtype(np.int64))
        for name, a in [*self.acts.items(), *self.others.items()]:
            known[name] = (tuple(a.shape[2:]), np.dtype(a.dtype))
        sensors = set()
        for name, (shape, dtype) in self.sensors.items():
            if name not in known and shape[:2] == (b, n):
                known[name] = (shape[2:], dtype)
                sensors.add(name)
        return known, sensors


def record_names(
    record: Sequence[str] | str, disc: Structure, b: int, n: int
) -> tuple[tuple, tuple, dict]:
    """``(names, sensor names, name → (shape, dtype))`` of the values to sample; a name that
    cannot be recorded is refused with the list of those that can."""
    if isinstance(record, str):
        record = (record,)
    known, sensors = disc.recordable(b, n)
    names: list[str] = []
    sens: list[str] = []
    for name in record:
        if name not in known:
            raise ValueError(
                f"cannot record {name!r}; recordable values: {', '.join(sorted(known))}"
            )
        if name not in names:
            names.append(name)
            if name in sensors:
                sens.append(name)
    return tuple(names), tuple(sens), {k: known[k] for k in names}


def discover_structure(
    program: Callable[[], Any],
    xp: Any,
    spec: tick.Spec,
    world: World,
    environment: Any,
    positions: np.ndarray,
    k: int,
) -> Structure:
    """The first round's structure: state, export, outputs and sensors (numpy zeros on JAX,
    where it is evaluated abstractly), with ``k`` neighbour slots and ``positions``
    ``(B, N, 3)`` m; outputs are checked to be fields of this ``(B, N)``."""
    b, n = spec.b, spec.n
    env_state0 = environment.init(np, world.env) if environment else {}

    def make(xp: Any, w: World, env_state: dict) -> tuple[Any, dict]:
        idx = xp.broadcast_to(xp.arange(n, dtype=np.int64)[None, :, None], (b, n, k))
        valid = xp.concatenate([xp.ones((b, n, 1), bool), xp.zeros((b, n, k - 1), bool)], axis=2)
        s = bare_state(xp, positions, env_state)
        box = inbox.EmptyInbox(xp, k)
        return tick.make_env(spec, xp, w, s, xp.ones((b, n), bool), idx, valid, box)

    state, export, out, sensors = discover(program, xp, make, world, env_state0)
    vel, acts, others = split_outputs(out)
    if vel is not None:
        kinematics.check_velocity(vel, b, n)
    for name, leaf in [*acts.items(), *others.items()]:
        check_leaf(name, leaf, b, n)
    return Structure(
        state=state,
        export=export,
        acts=acts,
        others=others,
        sensors={k2: (tuple(v.shape), np.dtype(v.dtype)) for k2, v in sensors.items()},
        env_state=env_state0,
    )


def initial_state(
    spec: tick.Spec,
    world: World,
    disc: Structure,
    positions: np.ndarray,
    ranges: np.ndarray | None = None,
) -> SimState:
    """The state before the first tick (numpy arrays) at ``positions`` ``(B, N, 3)`` m, with
    the first tick's network (the exact numpy search, padded to ``spec.plan.capacity``).

    ``ranges``: with an adaptive range, the settled ``(B, N)`` squared ranges at ``positions``
    for ``world.radius`` if the caller has them (:func:`.search.ranges.settled_ranges`; else
    computed here)."""
    b, n = spec.b, spec.n
    k = spec.plan.capacity

    def zeros_like(a: Any) -> np.ndarray:
        return np.zeros(tuple(a.shape), a.dtype)

    idx = np.broadcast_to(np.arange(n, dtype=np.int64)[None, :, None], (b, n, k)).copy()
    valid = np.zeros((b, n, k), bool)
    valid[:, :, 0] = True
    pos0 = positions.copy()
    s = make_state(
        tick=np.int64(0),
        pos=pos0,
        vel=np.zeros((b, n, 3)),
        goal=np.zeros((b, n, 3)),
        acts={kk: zeros_like(a) for kk, a in disc.acts.items()},
        last=np.full((b, n), -np.inf),
        rounds=np.zeros((b, n), np.int64),
        next=world.next0.copy(),
        state=map_kept(np.array, disc.state),
        ring=inbox.empty_ring(np, disc.export, spec.h),
        out={kk: zeros_like(a) for kk, a in disc.others.items()},
        idx=idx,
        valid=valid,
        edge=np.full((b, n, k - 1), inbox.NEVER, np.int64),
        flat=None,
        fresh=None,
        alive=np.ones((b, n), bool),
        env=tree_map(lambda a: np.array(a), disc.env_state),
        sent=np.zeros((b,), np.int64),
        delivered=np.zeros((b,), np.int64),
        nonfinite=np.zeros((b,), np.int64),
        bad_tick=np.full((b,), -1, np.int64),
        bad=np.zeros((b, n), bool),
        overflow=np.zeros((b,), bool),
        maxdeg=np.int64(0),
        ranges=(
            np.array(ranges)
            if ranges is not None and spec.plan.adapt
            else _initial_ranges(spec, world, pos0)
        ),
    )
    exact = dc_replace(spec, plan=search.SearchPlan(k, "exact", adapt=spec.plan.adapt))
    s = evolve(s, **tick.links(exact, np, world, s, np.int64(0), pos0))
    if s.links.idx.shape[2] != k:
        raise RuntimeError(f"initial neighbour capacity {k} too small; please report this")
    return evolve(s, maxdeg=np.int64(s.links.valid.sum(axis=2).max() - 1))


def _initial_ranges(spec: tick.Spec, world: World, pos0: np.ndarray) -> np.ndarray:
    """``(B, N)`` squared ranges of the first tick: the radio's, lowered where a device has more
    than ``adaptive_range`` devices within it (:mod:`.search.ranges`)."""
    r2 = (np.asarray(world.radius, float) ** 2)[:, None]
    b, n = spec.b, spec.n
    if not spec.plan.adapt:
        return np.broadcast_to(r2, (b, n)).copy()
    return settled_ranges(pos0, np.asarray(world.radius, float), spec.plan.adapt)


def bare_state(xp: Any, positions: np.ndarray, env_state: dict) -> SimState:
    """What the first round's environment reads of a state (discovery): the tick, positions,
    velocities, last rounds and the environment's state; every other field None."""
    b, n, _ = positions.shape

    def blank(cls: type, **given: Any) -> Any:
        return cls(**{f.name: given.get(f.name) for f in fields(cls)})

    return SimState(
        tick=xp.asarray(np.int64(0)),
        motion=blank(Motion, pos=xp.asarray(positions), vel=xp.zeros((b, n, 3))),
        clock=blank(Clock, last=xp.full((b, n), -np.inf)),
        memory=blank(Memory),
        links=blank(Links),
        counters=blank(Counters),
        env=env_state,
    )


def check_leaf(name: str, leaf: Any, b: int, n: int) -> None:
    """Refuse a named output that is not a field of this round's ``(B, N)``."""
    shape = tuple(getattr(leaf, "shape", ()))
    if shape[:2] != (b, n):
        raise ValueError(
            f"the program's output {name!r} must be a field with leading axes (B, N) = "
            f"({b}, {n}), got shape {shape}"
        )


__all__ = ["Structure", "discover_structure", "initial_state", "record_names"]
