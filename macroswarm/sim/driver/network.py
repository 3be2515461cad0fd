"""A fixed network of devices: try an aggregate program on a static topology.

Like ScaFi's ``gridLike`` simulator: devices at given positions, unit-disk neighbours within a
communication radius, no movement, no loss. It runs on the round runtime of
:mod:`macroswarm.engine` — the same platform round (:func:`~macroswarm.engine.aggregate`),
environment builder, inbox protocol, schedules, structure discovery, jit cache and input checks
as :class:`~macroswarm.sim.Simulation` — with a :class:`~macroswarm.engine.GatherInbox` (every
neighbour's last committed export). On numpy the rounds are a Python loop over whole-network
array operations; on JAX the whole run is one jitted ``lax.scan``.

Example:
    >>> from macroswarm.sim import Network
    >>> from macroswarm.lib import gradient
    >>> from macroswarm.core import mid
    >>> net = Network.grid(7, 7, step=1.0)
    >>> d = net.run(lambda: gradient(mid() == 0), rounds=20).outputs   # (1, 49)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...core import backend as _backend
from ...core.round import discover
from ...core.state import Export, State
from ...core.tree import tree_map
from ...engine import schedule as _schedule
from ...engine.checks import device_sensors, positive_dt, positive_int, replica_seeds
from ...engine.commit import commit
from ...engine.env import round_env
from ...engine.inbox import EmptyInbox, GatherInbox
from ...engine.jit import JitCache
from ...engine.platform import aggregate
from ...engine.pytree import ensure_registered, pytree
from ...engine.schedule import Schedule
from ..world.deployments import box_sides, grid_positions, uniform_box
from ..world.search import unit_disk_neighbours


@pytree
@dataclass(frozen=True)
class NetworkState:
    """The runner state of a :class:`Network` between rounds (a pytree).

    Attributes:
        state: the program's state, path → :class:`~macroswarm.core.state.Kept` with leaves
            ``(B, N, ...)``.
        export: path → :class:`~macroswarm.core.state.Sent` (value leaves ``(B, N, ...)``,
            domain mask ``(B, N)``).
        outputs: the last committed outputs, leaves ``(B, N, ...)``.
        last_time: ``(B, N)`` time of each device's last round, s (``-inf``: none yet).
        tick: the number of ticks run so far (a scalar int64).
        next_time: ``(B, N)`` time of each device's next round, s (``-inf``: not started).
    """

    state: State
    export: Export
    outputs: Any
    last_time: Any
    tick: Any
    next_time: Any


@pytree
@dataclass(frozen=True)
class NetworkInputs:
    """What a :class:`Network` run reads and never changes (a pytree).

    Attributes:
        ids: ``(B, N)`` device ids. seeds: ``(B,)`` uint64 replica seeds.
        sensors: name → ``(B, N, ...)``. nbr_vector: ``(B, N, K, 3)`` m.
        nbr_valid: ``(B, N, K)``. nbr_distance: ``(B, N, K)`` m.
        flat: ``(B, N, K-1)`` flat indices ``b * N + j`` of each neighbour slot.
        period: ``(B,)`` s between rounds. until: ``(B, N)`` s. phase: ``(B, N)`` s.
        mask: ``(R, B, N)`` explicit firing mask (or None).
    """

    ids: Any
    seeds: Any
    sensors: Any
    nbr_vector: Any
    nbr_valid: Any
    nbr_distance: Any
    flat: Any
    period: Any
    until: Any
    phase: Any
    mask: Any


@dataclass
class RunResult:
    """What :meth:`Network.run` returns.

    Attributes:
        outputs: the program's outputs after the last round, leaves ``(B, N, ...)`` (numpy).
        history: every round's outputs, leaves ``(R, B, N, ...)``, if requested, else None.
        state: the final :class:`NetworkState`, to continue a run
            (``run(..., state=result.state)``).
    """

    outputs: Any
    history: Any
    state: NetworkState


_COMPILED = JitCache(64)


class Network:
    """Devices at fixed positions with unit-disk neighbourhoods.

    Args:
        positions: ``(N, 3)``, ``(N, 2)``, ``(B, N, 3)`` or ``(B, N, 2)`` metres; B replicas
            share N.
        radius: communication range in metres (a number, or one per replica ``(B,)``).
        capacity: neighbour slots per device, self included (default: max degree + 1).
    """

    def __init__(
        self, positions: Any, radius: float | Sequence[float], *, capacity: int | None = None
    ):
        p = np.asarray(positions, dtype=float)
        if p.ndim in (2, 3) and p.shape[-1] == 2:
            p = np.concatenate([p, np.zeros(p.shape[:-1] + (1,))], axis=-1)
        if p.ndim == 2:
            p = p[None]
        if p.ndim != 3 or p.shape[-1] != 3:
            raise ValueError(
                f"positions must have shape (N, 3), (N, 2), (B, N, 3) or (B, N, 2); got "
                f"{np.shape(positions)}"
            )
        if p.shape[0] < 1 or p.shape[1] < 1:
            raise ValueError(
                f"a Network needs at least one replica and one device: positions of shape "
                f"(N, 3) or (B, N, 3) with B, N >= 1; got {np.shape(positions)}"
            )
        self.positions = p
        self.radius = radius
        self.idx, self.valid = unit_disk_neighbours(p, radius, capacity=capacity)
        b, n, k = self.idx.shape
        vec = p[np.arange(b)[:, None, None], self.idx] - p[:, :, None, :]
        self.nbr_vector = np.where(self.valid[..., None], vec, 0.0)
        self.nbr_distance = np.sqrt((self.nbr_vector**2).sum(axis=-1))
        self.flat = (self.idx[:, :, 1:] + (np.arange(b) * n)[:, None, None]).astype(np.int64)

    @property
    def shape(self) -> tuple[int, int]:
        """``(B, N)``: replicas × devices."""
        return self.positions.shape[0], self.positions.shape[1]

    @classmethod
    def grid(
        cls,
        rows: int,
        cols: int,
        step: float = 1.0,
        *,
        radius: float | None = None,
        replicas: int = 1,
    ) -> Network:
        """A ``rows × cols`` lattice (id = row·cols + col); default radius 1.5·step gives the
        8-neighbour (Moore) neighbourhood.

        ``rows``, ``cols`` and ``replicas`` are integers >= 1, ``step`` and ``radius`` finite
        and > 0 (a ValueError says which is not)."""
        for name, value in (("rows", rows), ("cols", cols)):
            try:
                positive_int(value, name)
            except ValueError:
                raise ValueError(
                    f"Network.grid needs rows and cols integers >= 1 (a rows x cols lattice of "
                    f"at least one device), got {name}={value!r}"
                ) from None
        replicas = positive_int(replicas, "replicas")
        p = grid_positions(rows, cols, step)
        return cls(
            np.broadcast_to(p, (replicas,) + p.shape), 1.5 * step if radius is None else radius
        )

    @classmethod
    def random(
        cls,
        n: int,
        radius: float,
        *,
        box: tuple[float, float] = (100.0, 100.0),
        replicas: int = 1,
        seed: int = 0,
    ) -> Network:
        """``n`` devices uniform in ``[0, box_x] × [0, box_y]``, replica ``b`` placed from seed
        ``seed + b`` (counter-based, as :func:`~macroswarm.sim.world.deployments.uniform_box`).

        ``n`` and ``replicas`` are integers >= 1, ``box`` a number or a pair ``(x, y)`` of
        finite sides > 0 m, ``radius`` finite and > 0 (a ValueError says which is not)."""
        seeds = replica_seeds(seed, positive_int(replicas, "replicas"))
        bx, by = box_sides(box, "Network.random box")
        dep = uniform_box(n, (0.0, 0.0), (bx, by))
        return cls(dep.positions(seeds.astype(np.uint64)), radius)

    # ------------------------------------------------------------------------------------
    def _inputs(
        self, sensors: dict | None, seed: Any, sched: Schedule, dt: float, rounds: int | None
    ) -> tuple[NetworkInputs, _schedule.Resolved]:
        b, n = self.shape
        sens = {"position": self.positions}
        sens.update(device_sensors(sensors or {}, b, n))
        seeds = replica_seeds(seed, b).astype(np.uint64)
        ids = np.broadcast_to(np.arange(n, dtype=np.int64), (b, n))
        res = sched.resolve(b, n, dt, rounds)
        _, phase = _schedule.first_round(np, res.kind, seeds, ids, res.period)
        inputs = NetworkInputs(
            ids=ids,
            seeds=seeds,
            sensors=sens,
            nbr_vector=self.nbr_vector,
            nbr_valid=self.valid,
            nbr_distance=self.nbr_distance,
            flat=self.flat,
            period=res.period,
            until=res.until,
            phase=phase,
            mask=res.mask,
        )
        return inputs, res

    def initial_state(
        self, program: Callable[[], Any], *, sensors: dict | None = None, backend: str = "numpy"
    ) -> NetworkState:
        """The runner state before the first round (nothing alive, nothing received)."""
        xp = _backend.get(backend)
        b, n = self.shape
        sens = {"position": self.positions, **device_sensors(sensors or {}, b, n)}
        k = self.valid.shape[2]
        ids = np.broadcast_to(np.arange(n, dtype=np.int64), (b, n))

        def make(xp_: Any, sens_: dict) -> tuple[Any, None]:
            env = round_env(
                xp_,
                ids=xp_.asarray(ids),
                seeds=xp_.asarray(np.arange(b, dtype=np.uint64)),
                tick=0,
                time=0.0,
                dt=1.0,
                sensors=sens_,
                nbr_vector=xp_.asarray(self.nbr_vector),
                nbr_valid=xp_.asarray(self.valid),
                inbox=EmptyInbox(xp_, k),
            )
            return env, None

        state, export, out, _ = discover(program, xp, make, sens)
        # strongly typed float64 clocks (jnp.full(..., -inf) would be weakly typed, and a run
        # continued from a result's state would then compile its scan a second time)
        st = NetworkState(
            state=state,
            export=export,
            outputs=tree_map(lambda a: np.zeros(a.shape, a.dtype), out),  # nothing committed
            last_time=np.full(self.shape, -np.inf, dtype=np.float64),
            tick=np.int64(0),
            next_time=np.full(self.shape, -np.inf, dtype=np.float64),
        )
        if xp is not np:
            ensure_registered()
            st = _to_device(st)
        return st

    def run(
        self,
        program: Callable[[], Any],
        rounds: int,
        *,
        sensors: dict[str, Any] | None = None,
        schedule: Schedule | str | Any = "sync",
        seed: int | Sequence[int] = 0,
        backend: str = "numpy",
        history: bool = False,
        state: NetworkState | None = None,
        dt: float = 1.0,
        fire_probability: float = 0.5,
    ) -> RunResult:
        """Run ``program`` for ``rounds`` ticks of ``dt`` seconds on this network.

        Args:
            program: zero-argument aggregate program (see :mod:`macroswarm.core`).
            rounds: number of ticks to run (>= 1; in synchronous rounds, one round each).
            sensors: name → ``(N, ...)`` or ``(B, N, ...)`` arrays; ``position`` is built in.
                An array whose first two axes are ``(B, N)`` is read per replica (when
                B == N, give per-device sensors as ``(B, N, ...)`` to avoid the ambiguity).
            schedule: when devices fire: a :class:`~macroswarm.engine.Schedule`, or
                ``"sync"`` (everyone every tick), ``"random"`` (each device fires with
                probability ``fire_probability`` per tick: ``Schedule.bernoulli``), or an
                explicit ``(rounds, B, N)`` boolean firing mask.
            seed: replica seed(s): an int ``s`` gives replicas seeds ``s, s+1, ...``; every
                seed in ``[0, 2**63)``.
            backend: ``"numpy"`` (eager) or ``"jax"`` (the whole run as one jitted scan). On
                JAX the compiled run is cached per program object (as ``jax.jit`` caches per
                function): a program must not read Python state that changes between runs —
                pass such data as ``sensors``.
            history: also return every round's outputs, leaves ``(R, B, N, ...)``.
            state: a :class:`NetworkState` to start from (``RunResult.state`` or
                :meth:`initial_state`).
            dt: seconds per tick (finite, > 0; what ``delta_time`` sees in synchronous rounds).
            fire_probability: the probability of ``schedule="random"``.
        Returns:
            A :class:`RunResult`; ``outputs`` has leading axes ``(B, N)``.
        """
        if isinstance(rounds, bool) or not isinstance(rounds, int | np.integer) or rounds < 1:
            raise ValueError(
                f"rounds must be an integer >= 1 (the number of ticks to run), got {rounds!r}; "
                "for the state before the first round use Network.initial_state(program)"
            )
        rounds = int(rounds)
        dt = positive_dt(dt)
        xp = _backend.get(backend)
        sched = _as_schedule(schedule, dt, fire_probability, rounds, self.shape)
        inputs, res = self._inputs(sensors, seed, sched, dt, rounds)
        all_fire = sched.all_fire(res, dt, rounds * dt)
        carry = (
            state
            if state is not None
            else self.initial_state(program, sensors=sensors, backend=backend)
        )
        if not isinstance(carry, NetworkState):
            raise ValueError(
                "state must be a NetworkState (RunResult.state or Network.initial_state(...)), "
                f"got {type(carry).__name__}"
            )
        key = (program, sched.kind, res.p, dt, rounds, history, all_fire)
        step = make_step(program, xp, sched.kind, res.p, dt, all_fire)
        if xp is np:
            carry, hist = _loop_numpy(step, inputs, carry, rounds, history)
        else:
            ensure_registered()
            inputs, carry = _to_device((inputs, carry))
            fn = _COMPILED.get(key, lambda: _scan(step, rounds, history))
            carry, hist = fn(inputs, carry)
        to_np = _backend.to_numpy
        return RunResult(
            outputs=to_np(carry.outputs), history=to_np(hist) if history else None, state=carry
        )


def _as_schedule(schedule: Any, dt: float, p: float, rounds: int, shape: tuple) -> Schedule:
    if isinstance(schedule, Schedule):
        return schedule
    if isinstance(schedule, str):
        if schedule == "sync":
            return Schedule.sync(1.0 / dt)
        if schedule == "random":
            if not 0.0 < p <= 1.0:
                raise ValueError(f"fire_probability must be in (0, 1], got {p}")
            return Schedule.bernoulli(p)
        raise ValueError(
            f"schedule must be a Schedule, 'sync', 'random' or a (rounds, B, N) boolean array, "
            f"got {schedule!r}"
        )
    m = np.asarray(schedule, dtype=bool)
    if m.shape != (rounds,) + shape:
        raise ValueError(
            f"an explicit schedule needs shape (rounds, B, N) = {(rounds,) + shape}, got {m.shape}"
        )
    return Schedule.explicit(m)


def make_step(
    program: Callable[[], Any], xp: Any, kind: str, p: float, dt: float, all_fire: bool
) -> Callable[[NetworkInputs, NetworkState, Any], tuple[NetworkState, Any]]:
    """``step(inputs, state, index) -> (state', outputs)``: one tick of a :class:`Network`: who
    fires, then the platform round (:func:`~macroswarm.engine.aggregate`), whose export and
    outputs are committed where fired.

    ``index`` counts the ticks of this run (it indexes an explicit schedule). With
    ``all_fire`` (synchronous rounds at the tick rate) every device commits without selection
    and ``delta_time`` is exactly ``dt``.
    """

    def step(inp: NetworkInputs, c: NetworkState, index: Any) -> tuple[NetworkState, Any]:
        i = c.tick
        fire, nxt = None, c.next_time  # None: every device fires (no selections)
        if not all_fire:
            first, _ = _schedule.first_round(xp, kind, inp.seeds, inp.ids, inp.period)
            nxt0 = xp.where(c.next_time > -np.inf, c.next_time, first)
            due, nxt = _schedule.advance(
                xp, kind, nxt0, inp.phase, i, dt, inp.seeds, inp.ids, inp.period,
                p=p, mask=inp.mask, index=index,
            )  # fmt: skip
            fire = due & (nxt0 < inp.until)
        env = round_env(
            xp,
            ids=inp.ids,
            seeds=inp.seeds,
            tick=i,
            time=i * dt,
            # synchronous rounds are exactly dt apart (time - last would add rounding error)
            dt=dt if all_fire else None,
            last_round=c.last_time,
            first_dt=dt,
            sensors=inp.sensors,
            nbr_vector=inp.nbr_vector,
            nbr_valid=inp.nbr_valid,
            nbr_distance=inp.nbr_distance,
            inbox=GatherInbox(c.export, inp.flat, inp.nbr_valid),
        )
        r = aggregate(program, env, c.state, fire=fire, export=c.export)
        outs = commit(xp, fire, r.outputs, c.outputs)
        new = NetworkState(
            state=r.state,
            export=commit(xp, fire, r.export, c.export),
            outputs=outs,
            last_time=commit(xp, fire, env.time, c.last_time),
            tick=i + 1,
            next_time=nxt,
        )
        return new, outs

    return step


def _loop_numpy(step: Callable, inputs: NetworkInputs, carry: NetworkState, rounds: int, history):
    hist = []
    for i in range(rounds):
        carry, out = step(inputs, carry, np.int64(i))
        if history:
            hist.append(out)
    if history:
        return carry, tree_map(lambda *xs: np.stack(xs), *hist)
    return carry, None


def _scan(step: Callable, rounds: int, history: bool) -> Callable:
    import jax
    import jax.numpy as jnp

    def scan(inp: NetworkInputs, c: NetworkState) -> Any:
        def body(c2: NetworkState, i: Any) -> Any:
            c3, out = step(inp, c2, i)
            return c3, (out if history else None)

        return jax.lax.scan(body, c, jnp.arange(rounds, dtype=np.int64))

    return scan


def _to_device(tree: Any) -> Any:
    import jax

    return jax.device_put(tree)


__all__ = ["Network", "NetworkInputs", "NetworkState", "RunResult"]
