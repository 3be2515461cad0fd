"""The swarm simulator: an aggregate program moving B replicas × N devices (see docs/simulation.md).

A :class:`Simulation` is a program + a deployment + an environment + a network model + faults +
platform settings. :meth:`Simulation.run` advances it in ticks of ``dt`` seconds (see
:mod:`.tick` for what a tick does) and samples it every ``record_every`` seconds. On numpy the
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

import hashlib
import math
import os
import time as _time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..core import backend as _backend
from ..core.context import EmptyInbox
from ..core.round import evaluate, silence
from ..core.tree import tree_map
from ..files import jsonable
from . import deployments as _deployments
from . import faults, inbox, kinematics, perception, rounds, tick, topology
from ._checks import finite_float, per_replica, positive_int, ticks_of
from .environment import Environment
from .faults import Failures
from .recording import ParquetSink, SimulationResult, write_side_files
from .rounds import Rounds

CHUNK_BYTES = 64 * 2**20  # streamed runs: samples per chunk so that a chunk stays below this


class Simulation:
    """A simulated swarm: B replicas × N devices running one aggregate program.

    Args:
        program: zero-argument aggregate program returning a velocity field ``(B, N, 3)`` (m/s)
            or a dict with ``"velocity"``, optional ``"actuators"`` (dict of fields) and any
            other named outputs.
        deployment: a :mod:`~macroswarm.sim.deployments` object, an ``(N, 2|3)`` /
            ``(B, N, 3)`` array of positions, or the path of a CSV file with x, y[, z] columns.
        replicas: B, the number of replicas.
        seed: an int (replica b gets ``seed + b``) or B ints.
        radius: communication range, m (a number or one per replica).
        dt: the tick, s.
        rounds: the round schedule (default :meth:`Rounds.sync` at 1 Hz).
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
        neighbour_search: JAX only: ``"dense"`` (all pairs per replica) or ``"cells"`` (a cell
            grid); default dense up to 512 devices.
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
        rounds: Rounds | None = None,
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
    ) -> None:
        if not callable(program):
            raise ValueError(f"program must be a zero-argument function, got {program!r}")
        self.program = program
        self.deployment = _deployments.resolve(deployment)
        b = self.replicas = positive_int(replicas, "replicas")
        n = self.n = self.deployment.n
        seeds = np.asarray(seed)
        if seeds.ndim == 0:
            if not np.issubdtype(seeds.dtype, np.integer) or int(seeds) < 0:
                raise ValueError(
                    f"seed must be a non-negative integer or {b} of them, got {seed!r}"
                )
            seeds = int(seeds) + np.arange(b, dtype=np.int64)
        if seeds.shape != (b,) or not np.issubdtype(seeds.dtype, np.integer) or np.any(seeds < 0):
            raise ValueError(
                f"seed must be a non-negative integer or {b} of them (one per replica), "
                f"got {seed!r}"
            )
        self.seeds = seeds.astype(np.int64)
        self.dt = finite_float(dt, "dt", low=0.0, strict=True)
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
        self.rounds = Rounds.sync(1.0) if rounds is None else rounds
        if not isinstance(self.rounds, Rounds):
            raise ValueError(
                "rounds must be Rounds.sync(...), Rounds.periodic(...) or Rounds.poisson(...)"
            )
        self._rounds = self.rounds.resolve(b, n, self.dt)
        self.failures = faults.as_events(failures)
        if environment is not None and not isinstance(environment, Environment):
            raise ValueError("environment must be an Environment(...) or None")
        self.environment = environment
        self.backend = backend
        self.xp = _backend.get(backend)
        self.capacity = None if capacity is None else positive_int(capacity, "capacity")
        if neighbour_search not in (None, "dense", "cells"):
            raise ValueError(
                f"neighbour_search must be 'dense', 'cells' or None, got {neighbour_search!r}"
            )
        self.neighbour_search = neighbour_search
        self.consts = self._consts(sensors or {}, params or {})
        self._fail = [f.resolve(self.seeds, n, e) for e, f in enumerate(self.failures)]
        self.initial_positions = self.deployment.positions(self.seeds.astype(np.uint64))
        if self.initial_positions.shape != (b, n, 3):
            raise ValueError(
                f"the deployment gave positions of shape {self.initial_positions.shape}, expected "
                f"(B, N, 3) = ({b}, {n}, 3)"
            )
        self.planar = bool(np.all(self.initial_positions[..., 2] == 0.0))
        self._compiled: dict[Any, Any] = {}
        self._learned: topology.Plan | None = None

    # -- configuration -----------------------------------------------------------------------
    def _consts(self, sensors: dict[str, Any], params: dict[str, Any]) -> dict[str, np.ndarray]:
        b, n = self.replicas, self.n
        reserved = {"position", "velocity"} | set(
            self.environment.sensor_names if self.environment else ()
        )
        out: dict[str, np.ndarray] = {}
        for name, v in sensors.items():
            if name in reserved:
                raise ValueError(f"sensor name {name!r} is provided by the simulator; rename it")
            a = np.asarray(v)
            if a.shape[:2] == (b, n) and not (a.shape[:1] == (n,) and b != n):
                pass
            elif a.shape[:1] == (n,):
                a = np.broadcast_to(a, (b,) + a.shape)
            else:
                raise ValueError(
                    f"sensor {name!r} has shape {a.shape}; give one value per device (N, ...) = "
                    f"({n}, ...) or per replica and device (B, N, ...) = ({b}, {n}, ...)"
                )
            out[name] = _widen(a)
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
            out[name] = _widen(np.broadcast_to(a[:, None], (b, n) + a.shape[1:]))
        return out

    def _static(self, duration: float) -> dict[str, Any]:
        b, n = self.replicas, self.n
        seeds = self.seeds.astype(np.uint64)
        ids = np.broadcast_to(np.arange(n, dtype=np.int64), (b, n)).copy()
        nxt, phase = rounds.first_round(np, self.rounds.kind, seeds, ids, self._rounds["period"])
        st: dict[str, Any] = {
            "ids": ids,
            "seeds": seeds,
            "radius": self.radius,
            "max_speed": self.max_speed,
            "loss": self.loss,
            "noise": self.noise,
            "max_age": np.floor(self.retention / self.dt + 1e-9).astype(np.int64),
            "period": self._rounds["period"],
            "until": self._rounds["until"],
            "phase": phase,
            "next0": nxt,
            "axes": np.array([1.0, 1.0, 0.0 if self.planar else 1.0]),
            "consts": self.consts,
            "env": self.environment.resolve(seeds, n, duration) if self.environment else {},
        }
        if self._fail:
            st["fail"] = faults.stack(self._fail)
        return st

    def config(self, duration: float | None = None) -> dict[str, Any]:
        """The fully resolved configuration (JSON-able)."""
        prog = self.program
        env_static = (
            self.environment.resolve(self.seeds.astype(np.uint64), self.n, duration or 0.0)
            if self.environment
            else {}
        )
        return jsonable(
            {
                "program": _name(prog),
                "replicas": self.replicas,
                "devices": self.n,
                "seeds": self.seeds,
                "deployment": self.deployment.config(),
                "radius": self.radius,
                "dt": self.dt,
                "rounds": self.rounds.config(self._rounds),
                "max_speed": self.max_speed,
                "actuation": self.actuation,
                "loss": self.loss,
                "retention": self.retention,
                "noise": self.noise,
                **({"noise_model": self.noise_model} if self.noise_model != "pair" else {}),
                "failures": [f.config(r) for f, r in zip(self.failures, self._fail, strict=True)],
                "environment": self.environment.config(env_static) if self.environment else None,
                "sensors": {k: _describe(v) for k, v in self.consts.items()},
                "backend": self.backend,
                "capacity": self.capacity,
                "neighbour_search": self.neighbour_search,
                "planar": self.planar,
            }
        )

    # -- structure discovery -----------------------------------------------------------------
    def _discover(self, static: dict, k: int) -> dict[str, Any]:
        """Evaluate the first round abstractly: state, export and output structure.

        On JAX this is ``jax.eval_shape`` (nothing is computed); the arrays returned are numpy
        zeros (state not alive, nothing exported).
        """
        b, n = self.replicas, self.n
        spec = self._spec(h=1, record=(), sensors_recorded=(), metrics={}, every=1, plan=None)
        env_state0 = self.environment.init(np, static["env"]) if self.environment else {}

        def first(xp: Any, st: dict, env_state: dict) -> Any:
            idx = xp.broadcast_to(xp.arange(n, dtype=np.int64)[None, :, None], (b, n, k))
            valid = xp.concatenate(
                [xp.ones((b, n, 1), bool), xp.zeros((b, n, k - 1), bool)], axis=2
            )
            carry = {
                "i": xp.asarray(np.int64(0)),
                "pos": xp.asarray(self.initial_positions),
                "vel": xp.zeros((b, n, 3)),
                "last": xp.full((b, n), -np.inf),
                "env": env_state,
            }
            box = EmptyInbox(xp, k)
            env, sensors = tick.make_env(
                spec, xp, st, carry, xp.ones((b, n), bool), idx, valid, box
            )
            out, export, state = evaluate(self.program, env, {})
            return out, export, state, sensors

        if self.xp is np:
            out, export, state, sensors = first(np, static, env_state0)
            export, state = silence(np, export, state)
        else:
            import jax
            import jax.numpy as jnp

            shapes = jax.eval_shape(lambda st, es: first(jnp, st, es), static, env_state0)
            out, export, state, sensors = jax.tree_util.tree_map(
                lambda a: np.zeros(a.shape, a.dtype), shapes
            )
        vel, acts, others = kinematics.split_outputs(out)
        if vel is not None:
            kinematics.check_velocity(vel, b, n)
        for name, leaf in [*acts.items(), *others.items()]:
            _check_leaf(name, leaf, b, n)
        return {
            "state": state,
            "export": export,
            "acts": acts,
            "others": others,
            "sensors": {k2: (tuple(v.shape), np.dtype(v.dtype)) for k2, v in sensors.items()},
            "env_state": env_state0,
        }

    def _spec(self, **kw: Any) -> tick.Spec:
        return tick.Spec(
            program=self.program,
            b=self.replicas,
            n=self.n,
            dt=self.dt,
            rounds=self.rounds.kind,
            actuation=self.actuation,
            noise=bool(np.any(self.noise > 0)),
            noise_model=self.noise_model,
            loss=bool(np.any(self.loss > 0)),
            failures=bool(self._fail),
            environment=self.environment,
            **kw,
        )

    def _carry0(self, spec: tick.Spec, static: dict, disc: dict, k: int, h: int) -> dict[str, Any]:
        """The carry before the first tick (numpy arrays; moved to the device for JAX), with
        the first tick's network (the exact numpy search, padded to the capacity ``k``: the
        same slots as the JAX search, which holds them in ascending id order too)."""
        b, n = self.replicas, self.n

        def zeros_like(a: Any) -> np.ndarray:
            return np.zeros(tuple(a.shape), a.dtype)

        idx = np.broadcast_to(np.arange(n, dtype=np.int64)[None, :, None], (b, n, k)).copy()
        valid = np.zeros((b, n, k), bool)
        valid[:, :, 0] = True
        pos0 = self.initial_positions.copy()
        carry = {
            "i": np.int64(0),
            "pos": pos0,
            "vel": np.zeros((b, n, 3)),
            "goal": np.zeros((b, n, 3)),
            "acts": {kk: zeros_like(a) for kk, a in disc["acts"].items()},
            "last": np.full((b, n), -np.inf),
            "rounds": np.zeros((b, n), np.int64),
            "next": static["next0"].copy(),
            "state": tree_map(lambda a: np.array(a), disc["state"]),
            "ring": inbox.empty_ring(np, disc["export"], h),
            "out": {kk: zeros_like(a) for kk, a in disc["others"].items()},
            "idx": idx,
            "valid": valid,
            "edge": np.full((b, n, k - 1), inbox.NEVER, np.int64),
            "alive": np.ones((b, n), bool),
            "env": tree_map(lambda a: np.array(a), disc["env_state"]),
            "sent": np.zeros((b,), np.int64),
            "delivered": np.zeros((b,), np.int64),
        }
        carry.update(tick.links(spec, np, static, carry, np.int64(0), pos0))
        if carry["idx"].shape[2] != k:
            raise RuntimeError(f"initial neighbour capacity {k} too small; please report this")
        if self.xp is not np:
            carry["overflow"] = np.zeros((b,), bool)
            carry["maxdeg"] = np.int64(carry["valid"].sum(axis=2).max() - 1)
            p = pos0.reshape(-1, 3)
            carry["lo"], carry["hi"] = p.min(axis=0), p.max(axis=0)
        return carry

    def _record_names(self, record: Sequence[str], disc: dict) -> tuple[tuple, tuple, dict]:
        """(names, sensor names, name → (shape, dtype)) of the values to sample."""
        if isinstance(record, str):
            record = (record,)
        b, n = self.replicas, self.n
        known: dict[str, tuple[tuple[int, ...], Any]] = {}
        for name in ("velocity", "goal"):
            known[name] = ((3,), np.dtype(np.float64))
        known["fired"] = ((), np.dtype(bool))
        known["alive"] = ((), np.dtype(bool))
        known["rounds"] = ((), np.dtype(np.int64))
        known["neighbours"] = ((), np.dtype(np.int64))
        for name, a in [*disc["acts"].items(), *disc["others"].items()]:
            known[name] = (tuple(a.shape[2:]), np.dtype(a.dtype))
        sensors = {}
        for name, (shape, dtype) in disc["sensors"].items():
            if name not in known and shape[:2] == (b, n):
                known[name] = (shape[2:], dtype)
                sensors[name] = True
        names, sens = [], []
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
                :class:`~macroswarm.sim.recording.Frame`; must be jnp-traceable on JAX).
            out: a folder: stream the samples to Parquet there (bounded memory) and write the
                resolved configuration, metrics and initial positions next to them.
            progress: called as ``progress(simulated_seconds_done, duration)`` after each
                chunk (with a progress callback, a run has at least 20 chunks on JAX, 100 on
                numpy).
            chunk: samples per chunk (default: the whole run in memory; bounded by
                ``CHUNK_BYTES`` when streaming).
        Returns:
            A :class:`SimulationResult`.
        """
        wall0 = _time.perf_counter()
        duration = finite_float(duration, "duration", low=0.0, strict=True)
        ticks = ticks_of(duration, self.dt, "duration")
        every_s = (
            self.dt
            if record_every is None
            else finite_float(record_every, "record_every", low=0.0, strict=True)
        )
        every = ticks_of(every_s, self.dt, "record_every")
        if every < 1 or ticks % every:
            raise ValueError(
                f"record_every = {every_s:g} s must be a multiple of dt = {self.dt:g} s that "
                f"divides the duration {duration:g} s"
            )
        n_samples = ticks // every
        metrics = dict(metrics or {})
        for name, fn in metrics.items():
            if not callable(fn):
                raise ValueError(f"metric {name!r} must be a function (frame, xp) -> (B,) values")
        folder = None if out is None else _prepare_folder(out)

        xp, b, n = self.xp, self.replicas, self.n
        static = self._static(duration)
        # ring of exports: one slot per tick of retention; one slot in all without loss
        h = int(np.max(static["max_age"])) + 1 if np.any(self.loss > 0) else 1
        if xp is np:
            idx0, _valid0 = topology.unit_disk_neighbours(self.initial_positions, self.radius)
            k = max(idx0.shape[2], self.capacity or 1)
            plan = None
        else:
            plan, _ = topology.initial_plan(
                self.initial_positions, self.radius, self.capacity, self.neighbour_search
            )
            # a later run of the same simulation starts from the capacities an earlier one grew
            # to (no second overflow, and the compiled program is reused)
            if self._learned is not None and self._learned.method == plan.method:
                plan = self._learned
            k = plan.capacity
        disc = self._discover(static, k)
        names, sens, shapes = self._record_names(record, disc)
        # every device fires in every tick (synchronous rounds at the tick rate, nobody removed,
        # nobody silenced before the end): the commits need no per-device selection
        all_fire = (
            self.rounds.kind == "sync"
            and not self._fail
            and bool(np.all(self._rounds["period"] <= self.dt * (1 + 1e-9)))
            and bool(np.all(self._rounds["until"] >= duration))
        )
        spec = self._spec(
            h=h,
            record=names,
            sensors_recorded=sens,
            metrics=metrics,
            every=every,
            plan=plan,
            all_fire=all_fire,
        )
        carry = self._carry0(spec, static, disc, k, h)
        if xp is not np:
            import jax

            static, carry = jax.device_put((static, carry))

        per_sample = b * n * (48 + sum(8 * max(1, math.prod(s)) for s, _ in shapes.values()))
        if chunk is not None:
            chunk = positive_int(chunk, "chunk")
        elif folder is not None:
            chunk = max(1, CHUNK_BYTES // per_sample)
        else:
            chunk = max(1, n_samples)
        if progress is not None and chunk >= n_samples:
            chunk = max(1, math.ceil(n_samples / (20 if xp is not np else 100)))
        chunk = max(1, min(chunk, max(1, n_samples)))

        sink = ParquetSink(folder, {k2: s for k2, (s, _) in shapes.items()}) if folder else None
        kept: list[dict] = []
        metric_parts: list[dict] = []
        reallocs: list[dict] = []
        try:
            done = 0
            while done < n_samples:
                size = min(chunk, n_samples - done)
                if xp is np:
                    carry, part = self._chunk_numpy(spec, static, carry, size)
                else:
                    carry, part, spec = self._chunk_jax(spec, static, carry, size, reallocs)
                part["times"] = (np.arange(done + 1, done + size + 1) * every) * self.dt
                done += size
                metric_parts.append(part["metrics"])
                if sink is not None:
                    sink.write(part)
                else:
                    kept.append(part)
                if progress is not None:
                    progress(done * every * self.dt, duration)
            if sink is not None:
                sink.close()
        except BaseException:
            if sink is not None:
                sink.abort()
            raise

        times = (np.arange(1, n_samples + 1) * every) * self.dt
        mets = {
            name: np.concatenate([np.asarray(p[name]).reshape(-1, b) for p in metric_parts])
            if metric_parts
            else np.zeros((0, b))
            for name in metrics
        }
        cfg = self.config(duration)
        cfg["duration"] = duration
        cfg["ticks"] = ticks
        cfg["retention_ticks"] = int(np.max(static["max_age"]))
        cfg["neighbours"] = (
            {"capacity": int(carry["idx"].shape[2]), "method": "cells (numpy, exact)"}
            if xp is np
            else spec.plan.config()
        )
        cfg["recording"] = {
            "every": every * self.dt,
            "every_ticks": every,
            "samples": n_samples,
            "outputs": {k2: {"shape": list(s), "dtype": str(d)} for k2, (s, d) in shapes.items()},
            "metrics": list(metrics),
        }
        stats = {
            "sent": np.asarray(carry["sent"]).tolist(),
            "delivered": np.asarray(carry["delivered"]).tolist(),
            "rounds": np.asarray(carry["rounds"]).sum(axis=1).tolist(),
            "reallocations": reallocs,
            "wall_s": _time.perf_counter() - wall0,
        }
        result = SimulationResult(
            times=times,
            metrics=mets,
            config=cfg,
            initial_positions=self.initial_positions.copy(),
            stats=stats,
            folder=folder,
        )
        if folder is None:
            result._positions = _cat([p["positions"] for p in kept], (0, b, n, 3))
            result._alive = _cat([p["alive"] for p in kept], (0, b, n))
            result._outputs = {
                k2: _cat([p["outputs"][k2] for p in kept], (0, b, n) + s)
                for k2, (s, _) in shapes.items()
            }
        else:
            write_side_files(folder, result)
        return result

    # numpy: a Python loop of whole-swarm ticks -----------------------------------------------
    def _chunk_numpy(self, spec: tick.Spec, static: dict, carry: dict, size: int):
        samples = []
        for _ in range(size):
            for _ in range(spec.every):
                carry, rec = tick.step(spec, np, static, carry)
            samples.append(tick.sample(spec, np, static, carry, rec))
        part = _stack_samples(samples)
        return carry, part

    # jax: one jitted scan per chunk, redone with larger capacities on overflow ----------------
    def _chunk_jax(self, spec: tick.Spec, static: dict, carry: dict, size: int, reallocs: list):
        import jax

        while True:
            key = (spec.plan, size, spec.record, tuple(spec.metrics.items()), spec.every, spec.h)
            fn = self._compiled.get(key)
            if fn is None:
                fn = jax.jit(_make_chunk(spec, size))
                # keep a few compiled programs per simulation: the last chunk of a run is often
                # shorter, and must not evict the one the next run starts with
                while len(self._compiled) >= 4:
                    self._compiled.pop(next(iter(self._compiled)))
                self._compiled[key] = fn
            start = {**carry, "overflow": carry["overflow"] & False}
            new, part = fn(static, start)
            if not bool(np.any(np.asarray(new["overflow"]))):
                part = jax.tree_util.tree_map(np.asarray, part)
                self._learned = spec.plan
                return new, part, spec
            needed = int(np.asarray(new["maxdeg"])) + 1
            plan = spec.plan.grown(
                self.n,
                needed,
                np.asarray(new.get("lo", carry["lo"])),
                np.asarray(new.get("hi", carry["hi"])),
            )
            reallocs.append(
                {
                    "at_tick": int(np.asarray(carry["i"])),
                    "from": spec.plan.config(),
                    "to": plan.config(),
                }
            )
            if plan == spec.plan:
                raise RuntimeError(
                    f"neighbour search overflow that larger capacities cannot fix ({plan}); "
                    "please report this"
                )
            carry = _pad_carry(carry, plan.capacity)
            spec = _replace_plan(spec, plan)


# -- helpers ------------------------------------------------------------------------------------


def _make_chunk(spec: tick.Spec, size: int) -> Callable[[dict, dict], Any]:
    import jax
    import jax.numpy as jnp

    def chunk(static: dict, carry: dict) -> Any:
        def one_tick(c: Any) -> Any:
            return tick.step(spec, jnp, static, c)

        rec_shape = jax.eval_shape(lambda c: one_tick(c)[1], carry)
        rec0 = jax.tree_util.tree_map(lambda s: jnp.zeros(s.shape, s.dtype), rec_shape)

        def sample_body(c: Any, _: Any) -> Any:
            if spec.every == 1:
                c2, rec = one_tick(c)
            else:

                def tick_body(cr: Any, _: Any) -> Any:
                    c3, r3 = one_tick(cr[0])
                    return (c3, r3), None

                (c2, rec), _ = jax.lax.scan(tick_body, (c, rec0), None, length=spec.every)
            return c2, tick.sample(spec, jnp, static, c2, rec)

        return jax.lax.scan(sample_body, carry, None, length=size)

    return chunk


def _replace_plan(spec: tick.Spec, plan: topology.Plan) -> tick.Spec:
    from dataclasses import replace

    return replace(spec, plan=plan)


def _pad_carry(carry: dict, k: int) -> dict:
    import jax.numpy as jnp

    idx, valid, edge = carry["idx"], carry["valid"], carry["edge"]
    kk = idx.shape[2]
    if kk >= k:
        return carry
    idx, valid = topology.pad_slots(jnp, idx, valid, k)
    b, n = edge.shape[:2]

    def pad(a: Any, value: Any) -> Any:
        return jnp.concatenate([a, jnp.full((b, n, k - kk), value, a.dtype)], axis=2)

    return {
        **carry,
        "idx": idx,
        "valid": valid,
        "edge": pad(edge, inbox.NEVER),
        "flat": pad(carry["flat"], 0),  # (index 0 is a valid ring entry; never fresh)
        "fresh": pad(carry["fresh"], False),
    }


def _stack_samples(samples: list[dict]) -> dict[str, Any]:
    return {
        "positions": np.stack([s["positions"] for s in samples]),
        "alive": np.stack([s["alive"] for s in samples]),
        "outputs": {k: np.stack([s["outputs"][k] for s in samples]) for k in samples[0]["outputs"]},
        "metrics": {
            k: np.stack([np.asarray(s["metrics"][k]) for s in samples])
            for k in samples[0]["metrics"]
        },
    }


def _cat(parts: list, empty_shape: tuple) -> np.ndarray:
    if not parts:
        return np.zeros(empty_shape)
    return np.concatenate([np.asarray(p) for p in parts])


def _name(fn: Any) -> str:
    return f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', repr(fn))}"


def _widen(a: np.ndarray) -> np.ndarray:
    if a.dtype == np.float32:
        return a.astype(np.float64)
    if a.dtype == np.int32:
        return a.astype(np.int64)
    return np.ascontiguousarray(a)


def _describe(a: np.ndarray) -> dict[str, Any]:
    d: dict[str, Any] = {"shape": list(a.shape), "dtype": str(a.dtype)}
    if a.size <= 10_000:
        d["values"] = a.tolist()
    else:
        d["sha256"] = hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()
    return d


def _check_leaf(name: str, leaf: Any, b: int, n: int) -> None:
    shape = tuple(getattr(leaf, "shape", ()))
    if shape[:2] != (b, n):
        raise ValueError(
            f"the program's output {name!r} must be a field with leading axes (B, N) = "
            f"({b}, {n}), got shape {shape}"
        )


def _prepare_folder(out: str | Path) -> Path:
    folder = Path(out)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ValueError(f"cannot create the output folder {str(folder)!r}: {e.strerror}") from None
    if not folder.is_dir() or not os.access(folder, os.W_OK):
        raise ValueError(f"the output folder {str(folder)!r} is not a writable folder")
    return folder


__all__ = ["Simulation"]
