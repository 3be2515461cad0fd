"""A fixed network of devices: try an aggregate program on a static topology.

Like ScaFi's ``gridLike`` simulator: devices at given positions, unit-disk neighbours within a
communication radius, rounds synchronous or random. The moving-swarm simulator builds on the
same engine.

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

from ..core import backend as _backend
from ..core.context import RoundEnv
from ..core.round import initial
from ..core.tree import tree_map
from .engine import Schedule, run_loop
from .neighbours import grid_positions, random_positions, unit_disk_neighbours


@dataclass
class RunResult:
    """What :meth:`Network.run` returns.

    Attributes:
        outputs: the program's outputs after the last round, leaves ``(B, N, ...)`` (numpy).
        history: every round's outputs, leaves ``(R, B, N, ...)``, if requested, else None.
        state: the final runner state, to continue a run (``run(..., state=result.state)``).
    """

    outputs: Any
    history: Any
    state: Any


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
        8-neighbour (Moore) neighbourhood."""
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
        """``n`` devices uniform in ``[0, box_x] × [0, box_y]`` (one placement per replica)."""
        return cls(random_positions(n, box=box, replicas=replicas, seed=seed), radius)

    # ------------------------------------------------------------------------------------
    def _static(self, xp: Any, sensors: dict[str, Any] | None, seed: Any) -> dict[str, Any]:
        b, n = self.shape
        sens = {"position": self.positions}
        for name, v in (sensors or {}).items():
            a = np.asarray(v)
            if a.shape[:2] == (b, n):
                pass
            elif a.shape[:1] == (n,):
                a = np.broadcast_to(a, (b,) + a.shape)
            else:
                raise ValueError(
                    f"sensor {name!r} has shape {a.shape}; give (N, ...) = ({n}, ...) or "
                    f"(B, N, ...) = ({b}, {n}, ...)"
                )
            if a.dtype == np.float32 or a.dtype == np.int32:
                a = a.astype(np.float64 if a.dtype == np.float32 else np.int64)
            sens[name] = a
        seeds = np.asarray(seed, dtype=np.int64)
        if seeds.ndim == 0:
            seeds = seeds + np.arange(b, dtype=np.int64)
        if seeds.shape != (b,):
            raise ValueError(
                f"seed must be an int or {b} ints (one per replica), got {seeds.shape}"
            )
        st = {
            "ids": np.broadcast_to(np.arange(n, dtype=np.int64), (b, n)),
            "seed": seeds.astype(np.uint64),
            "sensors": sens,
            "nbr_vector": self.nbr_vector,
            "nbr_valid": self.valid,
            "nbr_distance": self.nbr_distance,
            "flat": self.flat,
        }
        if xp is not np:
            st = tree_map(xp.asarray, st)
        return st

    def _schedule(self, schedule: Any, rounds: int, p: float, xp: Any) -> tuple[Schedule, Any]:
        if isinstance(schedule, str):
            if schedule not in ("sync", "random"):
                raise ValueError(
                    f"schedule must be 'sync', 'random' or a (rounds, B, N) boolean array, "
                    f"got {schedule!r}"
                )
            if not 0.0 < p <= 1.0:
                raise ValueError(f"fire_probability must be in (0, 1], got {p}")
            return Schedule(schedule, p=p), None
        m = np.asarray(schedule, dtype=bool)
        if m.shape != (rounds,) + self.shape:
            raise ValueError(
                f"an explicit schedule needs shape (rounds, B, N) = {(rounds,) + self.shape}, "
                f"got {m.shape}"
            )
        return Schedule("explicit"), xp.asarray(m)

    def initial_state(
        self, program: Callable[[], Any], *, sensors: dict | None = None, backend: str = "numpy"
    ) -> Any:
        """The runner state before the first round (nothing alive, nothing received)."""
        xp = _backend.get(backend)
        st = self._static(xp, sensors, 0)
        env = self._env(xp, st)
        state, export, out = initial(program, env)
        out0 = tree_map(lambda a: xp.zeros(a.shape, a.dtype), out)
        # a strongly typed float64 clock (jnp.full(..., -1.0) would be weakly typed, and a run
        # continued from a result's state would then compile its scan a second time)
        last = xp.full(self.shape, -1.0, dtype=np.float64)
        return (state, export, out0, last, xp.asarray(np.int64(0)))

    def _env(self, xp: Any, st: dict[str, Any]) -> RoundEnv:
        b, n = self.shape
        return RoundEnv(
            xp=xp,
            ids=st["ids"],
            seed=st["seed"],
            tick=0,
            time=xp.zeros((b, n)),
            dt=xp.ones((b, n)),
            sensors=st["sensors"],
            nbr_vector=st["nbr_vector"],
            nbr_valid=st["nbr_valid"],
            inbox=None,  # type: ignore[arg-type]
        )

    def run(
        self,
        program: Callable[[], Any],
        rounds: int,
        *,
        sensors: dict[str, Any] | None = None,
        schedule: str | Any = "sync",
        seed: int | Sequence[int] = 0,
        backend: str = "numpy",
        history: bool = False,
        state: Any = None,
        dt: float = 1.0,
        fire_probability: float = 0.5,
    ) -> RunResult:
        """Run ``program`` for ``rounds`` rounds on this network.

        Args:
            program: zero-argument aggregate program (see :mod:`macroswarm.core`).
            rounds: number of rounds (ticks of ``dt`` seconds).
            sensors: name → ``(N, ...)`` or ``(B, N, ...)`` arrays; ``position`` is built in.
                An array whose first two axes are ``(B, N)`` is read per replica (when
                B == N, give per-device sensors as ``(B, N, ...)`` to avoid the ambiguity).
            schedule: ``"sync"`` (everyone every round), ``"random"`` (each device fires with
                probability ``fire_probability`` per round: asynchronous rounds), or an explicit
                ``(rounds, B, N)`` boolean firing mask.
            seed: replica seed(s): an int ``s`` gives replicas seeds ``s, s+1, ...``.
            backend: ``"numpy"`` (eager) or ``"jax"`` (the whole run as one jitted scan). On
                JAX the compiled run is cached per program object (as ``jax.jit`` caches per
                function): a program must not read Python state that changes between runs —
                pass such data as ``sensors``.
            history: also return every round's outputs, leaves ``(R, B, N, ...)``.
            state: a runner state to start from (``RunResult.state`` or :meth:`initial_state`).
            dt: seconds per round (what ``delta_time`` sees in synchronous rounds).
        Returns:
            A :class:`RunResult`; ``outputs`` has leading axes ``(B, N)``.
        """
        if not isinstance(rounds, int | np.integer) or rounds < 0:
            raise ValueError(f"rounds must be a non-negative integer, got {rounds!r}")
        xp = _backend.get(backend)
        st = self._static(xp, sensors, seed)
        sched, mask = self._schedule(schedule, int(rounds), fire_probability, xp)
        if mask is not None:
            st["mask"] = mask
        carry = (
            state
            if state is not None
            else self.initial_state(program, sensors=sensors, backend=backend)
        )
        if xp is not np:
            carry = tree_map(xp.asarray, carry)
        carry, hist = run_loop(program, xp, sched, float(dt), st, carry, int(rounds), history)
        to_np = _backend.to_numpy
        return RunResult(
            outputs=to_np(carry[2]), history=to_np(hist) if history else None, state=carry
        )
