"""The swarm simulator: an aggregate program moving B replicas × N devices (see docs/simulation.md).

A :class:`Simulation` is a program + a deployment + an environment + a network model + faults +
platform settings. Its state is a :class:`~macroswarm.sim.driver.state.SimState` (a frozen pytree):
:meth:`Simulation.init` builds the first one and :meth:`Simulation.step` advances it by one tick of
``dt`` seconds (see :mod:`.tick` for what a tick does), so a user can own the loop;
:meth:`Simulation.run` is the driver that does it for ``duration`` seconds, sampling every
``record_every`` seconds through a :class:`~macroswarm.sim.recording.recorder.Recorder`. On numpy
the
ticks are a Python loop over whole-swarm array operations; on JAX the whole run — program,
movement, neighbour search with fixed capacity and overflow detection, faults, recording into
preallocated arrays — is one jitted ``lax.scan`` (one per chunk when streaming to Parquet). An
overflow of the neighbour capacity is detected inside the scan and the run (or the chunk) is
redone with larger capacities: never silently truncated.

Reproducibility: every random choice is counter-based on the replica's seed (deployment jitter,
round phases, message loss, noise, which devices fail, alarm spawns, the program's own draws),
so replica ``b`` of a batch equals the same seed run alone — bit for bit on numpy — and the two
backends agree within float tolerance.

Example:
    >>> from macroswarm.core import mid, normalize, nbr_vector
    >>> from macroswarm.lib import gradient
    >>> from macroswarm.sim import Simulation, deployments
    >>> def program():
    ...     return {"velocity": normalize(nbr_vector().sum()), "d": gradient(mid() == 0)}
    >>> sim = Simulation(program, deployments.grid((0, 0), (90, 90), step=10), radius=15.0)
    >>> result = sim.run(duration=20.0, record=("d",))
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace as dc_replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ...core import backend as _backend
from ...engine import schedule as _schedule
from ...engine import sharding as _sharding
from ...engine.checks import (
    device_sensors,
    finite_float,
    per_replica,
    positive_dt,
    positive_int,
    replica_seeds,
    widen,
)
from ...engine.pytree import ensure_registered
from ...engine.schedule import Schedule
from ...files import jsonable
from ..recording.result import SimulationResult
from ..world import deployments as _deployments
from ..world import faults, kinematics, perception, search
from ..world.environment import Environment
from ..world.faults import Failures
from . import chunks, runner, tick
from .describe import describe_array, program_name, program_values
from .initial import Structure, discover_structure, initial_state
from .runner import Runner
from .state import SimState, World


class Switches(NamedTuple):
    """The simulator's models a compiled program includes (:attr:`Simulation.switches`)."""

    noise: bool
    """position noise (some replica has σ > 0, or ``always_on``)"""
    loss: bool
    """message loss (some replica has D > 0, or ``always_on``)"""
    retention_ticks: int
    """the longest retention, ticks"""
    failures: bool
    """failure events"""


Event = Callable[[str], None]


class Simulation:
    """A simulated swarm: B replicas × N devices running one aggregate program.

    Args:
        program: zero-argument aggregate program returning a velocity field ``(B, N, 3)`` (m/s)
            or a dict with ``"velocity"``, optional ``"actuators"`` (dict of fields) and any
            other named outputs.
        deployment: a :mod:`~macroswarm.sim.world.deployments` object, an ``(N, 2|3)`` /
            ``(B, N, 3)`` array of positions, or the path of a CSV file with x, y[, z] columns.
        replicas: B, the number of replicas.
        seed: an int (replica b gets ``seed + b``) or B ints, each in ``[0, 2**63)``.
        radius: communication range, m (a number or one per replica).
        dt: the tick, s (finite, > 0).
        schedule: when devices run rounds (a :class:`~macroswarm.engine.Schedule`; default
            ``Schedule.sync(1.0)``, every device at 1 Hz).
        max_speed: m/s (a number or one per replica).
        actuation: ``"round"`` (a goal holds one round period after its round) or ``"long"``
            (until the device's next round revises it).
        loss: probability D that one delivery is lost (a number or one per replica).
        retention: seconds a received export stays valid (>= dt; a number or per replica).
        noise: σ = P of the position perception, m (a number or one per replica).
        noise_model: how neighbour vectors are noisy: ``"pair"`` (one draw per pair) or
            ``"position"`` (the paper's: from the perceived positions); see
            :mod:`.perception`.
        failures: a :class:`Failures` event, a list of them, or None.
        environment: an :class:`Environment` (obstacles, alarms, ...) or None.
        sensors: per-device constant properties: name → ``(N, ...)`` or ``(B, N, ...)``.
        params: per-replica scenario parameters: name → a number or ``(B,)`` values; a program
            reads them with ``sense(name)`` as ``(B, N)`` fields.
        backend: ``"numpy"`` or ``"jax"``.
        capacity: neighbour slots per device, self included (default: from the initial
            topology with headroom, grown on overflow). Pin it to compare runs of different
            batches slot for slot.
        neighbour_search: JAX only: ``"dense"`` (all pairs per replica), ``"cells"`` (a cell
            grid, searched every tick) or ``"verlet"`` (lists of the devices within the range
            plus a skin, built by the cell grid and kept while nobody moved more than half the
            skin: :mod:`macroswarm.sim.world.search.verlet`); default dense up to 512
            devices, else verlet where a list lasts a few ticks at ``max_speed`` and cells
            where it would not. The same neighbours, bit for bit, whichever is used.
        adaptive_range: transmit power control: a device with more than this many devices
            within ``radius`` lowers its own range toward that many, and a link needs each end
            within the other's range (:mod:`macroswarm.sim.world.search.ranges`). None (default):
            everyone in range, the unit disk. Where nobody has more than ``m`` devices in range
            the two are identical; a crowding swarm keeps ``K`` (and the cost of a tick)
            bounded instead of growing it.
        threads: JAX only: run the replicas as this many equal groups at once, one thread
            each (:mod:`macroswarm.sim.world.groups`; the same simulation as one batch, bit for
            bit; a metric summed over the devices may differ in its last bits). None
            (default): one group per core this process may use; lowered to a count that
            divides the replicas into equal groups of two or more; 1: one batch. A run with an
            environment, or sharded, is one batch.
        shard: JAX only: spread one run over several JAX devices (GPUs, or host devices):
            ``"replicas"`` splits the B axis evenly over them (data parallel: each replica's
            computation stays on one device; B must be a multiple of the device count, and
            two or more replicas per device keep the results bit for bit);
            ``"devices"`` splits the N axis of the swarm (N must be a multiple of it): XLA's
            partitioning (GSPMD) of the same jitted program, not a hand-written spatial halo
            exchange — the neighbour gathers and the neighbour search read rows of other
            devices, so XLA exchanges the gathered arrays every tick (communication grows with
            N). None (default): one device, as before. See :mod:`macroswarm.engine.sharding`
            and docs/howto/gpu.md for how far the results are identical to the unsharded run.
        shard_devices: with ``shard``: how many of ``jax.devices()`` (the first ones), or a
            list of JAX devices; None (default): all of them.
    """

    def __init__(
        self,
        program: Callable[[], Any],
        deployment: Any,
        *,
        replicas: int = 1,
        seed: int | Sequence[int] = 0,
        radius: float | Sequence[float],
        dt: float = 1.0,
        schedule: Schedule | None = None,
        max_speed: float | Sequence[float] = 1.0,
        actuation: str = "round",
        loss: float | Sequence[float] = 0.0,
        retention: float | Sequence[float] = 5.0,
        noise: float | Sequence[float] = 0.0,
        noise_model: str = "pair",
        failures: Failures | Sequence[Failures] | None = None,
        environment: Environment | None = None,
        sensors: dict[str, Any] | None = None,
        params: dict[str, Any] | None = None,
        backend: str = "numpy",
        capacity: int | None = None,
        neighbour_search: str | None = None,
        adaptive_range: int | None = None,
        threads: int | None = None,
        shard: str | None = None,
        shard_devices: int | Sequence[Any] | None = None,
        always_on: str | Sequence[str] = (),
        runner: Runner | None = None,
    ) -> None:
        self._args = {
            k: v for k, v in locals().items() if k not in ("self", "__class__")
        }  # (what :meth:`replace` starts from)
        if not callable(program):
            raise ValueError(f"program must be a zero-argument function, got {program!r}")
        self.program = program
        self.deployment = _deployments.resolve(deployment)
        b = self.replicas = positive_int(replicas, "replicas")
        n = self.n = self.deployment.n
        self.seeds = replica_seeds(seed, b)
        self.dt = positive_dt(dt)
        self.radius = per_replica(radius, b, "radius", low=0.0, strict_low=True, unit="m")
        self.max_speed = per_replica(max_speed, b, "max_speed", low=0.0, unit="m/s")
        self.loss = per_replica(loss, b, "loss", low=0.0, high=1.0)
        self.noise = per_replica(noise, b, "noise", low=0.0, unit="m")
        if noise_model not in perception.MODELS:
            raise ValueError(
                f"noise_model must be 'pair' (one draw per neighbour pair) or 'position' "
                f"(the paper's, from perceived positions), got {noise_model!r}"
            )
        self.noise_model = noise_model
        self.retention = per_replica(retention, b, "retention", low=self.dt * (1 - 1e-9), unit="s")
        if actuation not in kinematics.MODES:
            raise ValueError(
                f"actuation must be 'round' (valid until the next round) or 'long' (valid until "
                f"revised), got {actuation!r}"
            )
        self.actuation = actuation
        self.schedule = Schedule.sync(1.0) if schedule is None else schedule
        if not isinstance(self.schedule, Schedule):
            raise ValueError(
                "schedule must be a Schedule: Schedule.sync(...), .periodic(...), .poisson(...), "
                f".bernoulli(p) or .explicit(mask); got {self.schedule!r}"
            )
        self._schedule = self.schedule.resolve(b, n, self.dt)
        self.failures = faults.as_events(failures)
        if environment is not None and not isinstance(environment, Environment):
            raise ValueError("environment must be an Environment(...) or None")
        self.environment = environment
        self.backend = backend
        self.xp = _backend.get(backend)
        if self.xp is not np:
            ensure_registered()
        self.capacity = None if capacity is None else positive_int(capacity, "capacity")
        if neighbour_search not in (None, "dense", "cells", "verlet"):
            raise ValueError(
                "neighbour_search must be 'dense', 'cells', 'verlet' or None, got "
                f"{neighbour_search!r}"
            )
        self.neighbour_search = neighbour_search
        self.adaptive_range = (
            None if adaptive_range is None else positive_int(adaptive_range, "adaptive_range")
        )
        self.threads = None if threads is None else positive_int(threads, "threads")
        self.shard = shard
        self._layout = _sharding.layout(shard, shard_devices, b, n, backend=backend)
        on = (always_on,) if isinstance(always_on, str) else tuple(always_on)
        unknown = sorted(set(on) - {"noise", "loss"})
        if unknown:
            raise ValueError(
                f"always_on: {unknown} are not models that can be switched on at zero; "
                "use 'noise' and/or 'loss'"
            )
        self.always_on = on
        self.consts = self._consts(sensors or {}, params or {})
        self._fail = [f.resolve(self.seeds, n, e) for e, f in enumerate(self.failures)]
        self.initial_positions = self.deployment.positions(self.seeds.astype(np.uint64))
        if self.initial_positions.shape != (b, n, 3):
            raise ValueError(
                f"the deployment gave positions of shape {self.initial_positions.shape}, expected "
                f"(B, N, 3) = ({b}, {n}, 3)"
            )
        self.planar = bool(np.all(self.initial_positions[..., 2] == 0.0))
        self.runner = Runner() if runner is None else runner
        self._frozen = True

    def __setattr__(self, name: str, value: Any) -> None:
        if getattr(self, "_frozen", False):
            raise AttributeError(
                f"a Simulation is a frozen configuration: {name!r} cannot be set; make another "
                f"with sim.replace({name}=...)"
            )
        object.__setattr__(self, name, value)

    def replace(self, **changes: Any) -> Simulation:
        """Another simulation with the given constructor arguments changed (checked anew),
        e.g. ``sim.replace(threads=1, always_on=("loss",))``. It has its own :class:`Runner`
        unless ``runner=`` is given."""
        unknown = sorted(set(changes) - set(self._args))
        if unknown:
            raise TypeError(
                f"Simulation.replace: {unknown} are not constructor arguments; "
                f"choose among {sorted(self._args)}"
            )
        args = {**self._args, "runner": None, **changes}
        return Simulation(args.pop("program"), args.pop("deployment"), **args)

    def sharing(self, first: Simulation) -> Simulation:
        """This simulation run with ``first``'s program object and compiled chunks (JAX traces
        nothing again; see :meth:`Runner.with_compiled`).

        Only for a simulation of the same structure as ``first`` — the same program and
        metrics (code and captured values), replicas, devices and platform settings, only
        per-replica data differing — as the experiments' batching plans them; anything else
        would run ``first``'s program.

        Raises:
            ValueError: ``first`` has another number of replicas or devices, or backend.
        """
        mine, theirs = (
            (self.replicas, self.n, self.backend),
            (first.replicas, first.n, first.backend),
        )
        if mine != theirs:
            raise ValueError(
                f"sharing: (replicas, devices, backend) = {mine} differ from the first "
                f"simulation's {theirs}"
            )
        # (first's environment: its static settings are the same)
        return self.replace(
            program=first.program,
            environment=first.environment,
            runner=first.runner.with_compiled(),
        )

    @property
    def failure_events(self) -> list[dict[str, np.ndarray]]:
        """The failure events resolved per replica, in order: ``removed`` ``(B, N)`` bool (who
        fails), ``at`` ``(B,)`` and ``back`` ``(B,)`` seconds (inf: never back). Read-only."""
        return [{k: v.copy() for k, v in f.items()} for f in self._fail]

    # -- configuration -----------------------------------------------------------------------
    def _consts(self, sensors: dict[str, Any], params: dict[str, Any]) -> dict[str, np.ndarray]:
        b, n = self.replicas, self.n
        reserved = {"position", "velocity"} | set(
            self.environment.sensor_names if self.environment else ()
        )
        out = device_sensors(sensors, b, n, reserved)
        for name, v in params.items():
            if name in reserved or name in out:
                raise ValueError(f"parameter name {name!r} clashes with a sensor; rename it")
            a = np.asarray(v)
            if a.ndim == 0:
                a = np.full(b, a)
            if a.shape[:1] != (b,):
                raise ValueError(
                    f"parameter {name!r} must be a number or one value per replica ({b},), got "
                    f"shape {a.shape}"
                )
            out[name] = widen(np.broadcast_to(a[:, None], (b, n) + a.shape[1:]))
        return out

    def world(self, duration: float) -> World:
        """The run's inputs (numpy arrays) for a run of ``duration`` seconds."""
        b, n = self.replicas, self.n
        seeds = self.seeds.astype(np.uint64)
        ids = np.broadcast_to(np.arange(n, dtype=np.int64), (b, n)).copy()
        res = self._schedule
        nxt, phase = _schedule.first_round(np, res.kind, seeds, ids, res.period)
        return World(
            ids=ids,
            seeds=seeds,
            radius=self.radius,
            max_speed=self.max_speed,
            loss=self.loss,
            noise=self.noise,
            max_age=np.floor(self.retention / self.dt + 1e-9).astype(np.int64),
            period=res.period,
            until=res.until,
            phase=phase,
            next0=nxt,
            axes=np.array([1.0, 1.0, 0.0 if self.planar else 1.0]),
            consts=self.consts,
            env=self.environment.resolve(seeds, n, duration) if self.environment else {},
            fail=faults.stack(self._fail) if self._fail else None,
            mask=res.mask,
        )

    def config(self, duration: float | None = None) -> dict[str, Any]:
        """The fully resolved configuration (JSON-able): what a run is asked to do."""
        env_static = (
            self.environment.resolve(self.seeds.astype(np.uint64), self.n, duration or 0.0)
            if self.environment
            else {}
        )
        return jsonable(
            {
                "program": program_name(self.program),
                "program_values": program_values(self.program),
                "replicas": self.replicas,
                "devices": self.n,
                "seeds": self.seeds,
                "deployment": self.deployment.config(),
                "radius": self.radius,
                "dt": self.dt,
                "schedule": self.schedule.config(self._schedule),
                "max_speed": self.max_speed,
                "actuation": self.actuation,
                "loss": self.loss,
                "retention": self.retention,
                "noise": self.noise,
                **({"noise_model": self.noise_model} if self.noise_model != "pair" else {}),
                "failures": [f.config(r) for f, r in zip(self.failures, self._fail, strict=True)],
                "environment": self.environment.config(env_static) if self.environment else None,
                "sensors": {k: describe_array(v) for k, v in self.consts.items()},
                "backend": self.backend,
                "capacity": self.capacity,
                "neighbour_search": self.neighbour_search,
                **({"adaptive_range": self.adaptive_range} if self.adaptive_range else {}),
                **({"threads": self.threads} if self.threads is not None else {}),
                **({"shard": self._layout.config()} if self._layout is not None else {}),
                "planar": self.planar,
            }
        )

    # -- structure discovery -----------------------------------------------------------------
    def _discover(self, world: World, k: int, lo: int = 0, hi: int | None = None) -> Structure:
        """The program's structure on replicas ``lo:hi`` (default all) of ``world``'s."""
        hi = self.replicas if hi is None else hi
        spec = dc_replace(self._spec(h=1, duration=0.0), b=hi - lo)
        positions = self.initial_positions[lo:hi]
        args = (self.program, self.xp, spec, world, self.environment, positions, k)
        if self.xp is np:
            return discover_structure(*args)
        # JAX discovers abstractly: the structure follows from the program (checked pure), the
        # static settings, the initial positions and the inputs' shapes; a later run with the
        # same ones reuses it instead of tracing the program again
        import jax

        env0 = self.environment.init(np, world.env) if self.environment else {}
        leaves, tree = jax.tree_util.tree_flatten((world, env0))
        key = (
            k,
            lo,
            chunks.static_key(spec),
            tree,
            tuple((np.shape(a), np.asarray(a).dtype.str) for a in leaves),
        )
        disc = self._remembered("structure", key, lambda: discover_structure(*args))
        return dc_replace(disc, env_state=env0)  # (this run's: arrays, not shapes)

    def _settled_ranges(self) -> np.ndarray | None:
        """With ``adaptive_range``: the first tick's ``(B, N)`` squared ranges at the initial
        positions (:func:`.search.ranges.settled_ranges`), computed once for these settings."""
        if not self.adaptive_range:
            return None
        from ..world.search.ranges import settled_ranges

        def settle() -> np.ndarray:
            rho2 = settled_ranges(self.initial_positions, self.radius, self.adaptive_range)
            rho2.setflags(write=False)
            return rho2

        return self._remembered("ranges", (self.radius.tobytes(), self.adaptive_range), settle)

    def _remembered(self, name: str, key: Any, make: Callable[[], Any]) -> Any:
        return self.runner.remembered(name, key, self.initial_positions, make)

    @property
    def switches(self) -> Switches:
        """The simulator's models this simulation turns on, as its compiled program depends
        on them (with loss, the exports' ring has one slot per tick of the longest retention;
        without, one slot)."""
        ticks = int(np.max(np.floor(self.retention / self.dt + 1e-9)))
        noise = "noise" in self.always_on or bool(np.any(self.noise > 0))
        loss = "loss" in self.always_on or bool(np.any(self.loss > 0))
        return Switches(noise, loss, ticks, bool(self._fail))

    def _spec(
        self, *, h: int, duration: float, all_fire: bool | None = None, **kw: Any
    ) -> tick.Spec:
        noise, loss, _, failures = self.switches
        if all_fire is None:
            all_fire = not self._fail and self.schedule.all_fire(self._schedule, self.dt, duration)
        return tick.Spec(
            program=self.program,
            b=self.replicas,
            n=self.n,
            dt=self.dt,
            schedule=self.schedule.kind,
            p=float(self._schedule.p),
            actuation=self.actuation,
            noise=noise,
            noise_model=self.noise_model,
            loss=loss,
            failures=failures,
            environment=self.environment,
            h=h,
            all_fire=all_fire,
            shard=self._layout,
            **kw,
        )

    def _ring_length(self) -> int:
        _, loss, ticks, _ = self.switches  # (ticks: the largest of World.max_age)
        return ticks + 1 if loss else 1

    def _first_plan(self) -> search.SearchPlan:
        plan = self._initial_plan()
        # a later run of the same simulation starts from the capacities an earlier one grew
        # to (no second overflow, and the compiled program is reused) unless its settings
        # changed since (then the first plan it grew from is another one)
        learned = self.runner.learned
        if learned is not None and learned[0] == plan:
            return learned[1]
        return plan

    def _initial_plan(self) -> search.SearchPlan:
        """The neighbour plan of the settings at the initial positions (computed once)."""
        key = (
            self.xp is np,
            self.radius.tobytes(),
            self.capacity,
            self.neighbour_search,
            self.adaptive_range,
            self.max_speed.tobytes(),  # (the verlet skin follows the top speed per tick)
            self.dt,
        )

        def plan() -> search.SearchPlan:
            ranges = self._settled_ranges()
            if self.xp is np:
                idx0, _ = search.unit_disk_neighbours(
                    self.initial_positions, self.radius, ranges=ranges
                )
                return search.SearchPlan(
                    max(idx0.shape[2], self.capacity or 1), "exact", adapt=self.adaptive_range or 0
                )
            return search.initial_plan(
                self.initial_positions,
                self.radius,
                self.capacity,
                self.neighbour_search,
                self.adaptive_range or 0,
                ranges,
                step=float(np.max(self.max_speed)) * self.dt,
            )[0]

        return self._remembered("plan", key, plan)

    # -- a user-owned loop -------------------------------------------------------------------
    def init(self, duration: float) -> tuple[World, SimState]:
        """The inputs and the state before the first tick, for :meth:`step`.

        Args:
            duration: the run's length, s (an environment schedules its events within it;
                devices whose ``until`` is beyond it fire in every tick).
        Returns:
            ``(world, state)``: on JAX both are on the device.
        """
        duration = finite_float(duration, "duration", low=0.0, strict=True)
        world = self.world(duration)
        spec = self._step_spec(world, duration)
        disc = self._discover(world, spec.plan.capacity)
        state = initial_state(spec, world, disc, self.initial_positions, self._settled_ranges())
        if self.xp is not np:
            import jax

            if self._layout is None:
                world, state = jax.device_put((world, state))
            else:
                world, state = self._layout.place((world, state))
        return world, state

    def step(self, world: World, state: SimState) -> SimState:
        """One tick of ``dt`` seconds: the state after it (jitted on JAX).

        Example:
            >>> world, state = sim.init(duration=100.0)     # doctest: +SKIP
            >>> for _ in range(100):                         # doctest: +SKIP
            ...     state = sim.step(world, state)
            >>> state.motion.pos                              # (B, N, 3), m  # doctest: +SKIP

        On JAX the neighbour capacity is fixed; a step whose topology needs more slots sets
        ``state.links.overflow`` (:meth:`run` regrows it and redoes the chunk).
        """
        spec = self._step_spec(world, math.inf, k=int(state.links.idx.shape[2]))
        if self.xp is np:
            return tick.step(spec, np, world, state)[0]
        return chunks.step_jax(spec, self.runner.compiled)(world, state)

    def pure_step(self, state: SimState) -> Callable[[World, SimState], SimState]:
        """The tick as a pure function ``(world, state) -> state`` for ``state``'s neighbour
        capacity, not jitted: for the user's own JAX transformations (``jax.lax.scan``,
        ``jax.grad``, ``jax.checkpoint``, ``jax.vmap``). Same tick as :meth:`step`; a state
        whose topology needs more slots sets ``overflow`` and is not regrown here."""
        spec = self._step_spec(None, math.inf, k=int(state.links.idx.shape[2]))

        def one(world: World, s: SimState) -> SimState:
            return tick.step(spec, self.xp, world, s)[0]

        return one

    def _step_spec(self, world: World | None, duration: float, k: int | None = None) -> tick.Spec:
        plan = self._first_plan()
        if k is not None and k != plan.capacity:
            plan = _replace_plan_capacity(plan, k)
        return self._spec(h=self._ring_length(), duration=duration, plan=plan)

    # -- running -----------------------------------------------------------------------------
    def run(
        self,
        duration: float,
        *,
        record_every: float | None = None,
        record: Sequence[str] = (),
        metrics: dict[str, Callable[[Any, Any], Any]] | None = None,
        out: str | Path | None = None,
        progress: Callable[[float, float], None] | None = None,
        chunk: int | None = None,
        on_event: Event | None = None,
        on_chunk: Callable[[dict[str, Any]], None] | None = None,
    ) -> SimulationResult:
        """Run for ``duration`` seconds, sampling every ``record_every`` seconds.

        Args:
            duration: simulated seconds (a whole number of ticks).
            record_every: seconds between samples (a whole number of ticks dividing the
                duration; default ``dt``). The first sample is at ``record_every``.
            record: per-device values to sample: the program's named outputs and actuators,
                ``velocity`` (applied, m/s), ``goal`` (the last velocity goal), ``fired``,
                ``rounds`` (rounds run so far), ``neighbours`` (devices in range), ``alive``,
                and any sensor (``position`` as perceived, environment sensors, constants).
            metrics: name → ``fn(frame, xp) -> (B,)``, evaluated at each sample (see
                :class:`~macroswarm.metrics.Frame`; must be jnp-traceable on JAX).
            out: an empty (or new) folder: stream the samples to Parquet there (memory bounded
                independently of the duration) and write the configuration, outcome, metrics
                and initial positions next to them.
            progress: called as ``progress(simulated_seconds_done, duration)`` after each
                chunk. It does not change how the run is chunked (nor, then, its results).
            chunk: samples per chunk (default: about 1/20 of the run; at most
                ``CHUNK_BYTES`` of samples when streaming).
            on_event: called with short messages for a person: ``"compiling ..."`` (JAX,
                before the first chunk of a shape) and ``"neighbour capacity 21 → 33,
                recompiling"`` when the neighbour capacity grows.
            on_chunk: called after each recorded chunk with its samples: ``times`` ``(S,)`` s,
                ``positions`` ``(S, B, N, 3)``, ``alive`` ``(S, B, N)``, ``outputs`` name →
                ``(S, B, N, ...)`` and ``metrics`` name → ``(S, B)`` (what
                :meth:`macroswarm.viz.viewer.LiveFeed.push` takes; read-only). The run waits
                for it to return, so it can hold the run (a live viewer's pause).
        Returns:
            A :class:`SimulationResult`.
        """
        req = runner.request(self, duration, record_every, record, metrics, out, chunk)
        return runner.run(self, req, progress, on_event, on_chunk)


# -- helpers ------------------------------------------------------------------------------------


def _replace_plan_capacity(plan: search.SearchPlan, k: int) -> search.SearchPlan:
    return dc_replace(plan, capacity=k)


__all__ = ["Simulation", "Switches"]
