"""One tick of the world, written once for numpy and JAX (``xp``), and the sample taken from it.

Order of a tick ``i`` at time ``t = i · dt``:

1. failures and topology, as computed at the end of tick ``i - 1`` (:func:`links`): who is
   alive (removed devices lose their state: they come back fresh); unit-disk neighbours of
   the alive devices at their true positions; per-edge arrival ticks carried over from the
   previous topology;
2. rounds: who fires in ``[t, t + dt)`` (:mod:`macroswarm.engine.schedule`);
3. perception: sensed position and neighbour vectors (with noise), environment sensors;
4. the platform round (:func:`macroswarm.engine.platform.aggregate`): the program is
   evaluated for every device; the devices that fire commit their state, export, outputs and
   actuation goals; the others keep theirs;
5. network: this tick's exports enter the ring; every fired sender's export is delivered to
   each neighbour unless lost (read from tick ``i + 1`` on);
6. actuation: valid goals are applied (clamped), the environment reacts to the actuators, and
   positions are integrated: ``p ← p + v · dt``; then the network of tick ``i + 1`` is
   computed from the new positions (:func:`links`).

The state is a :class:`~macroswarm.sim.driver.state.SimState`, the inputs a
:class:`~macroswarm.sim.driver.state.World`, the static configuration a :class:`Spec`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from dataclasses import replace as _replace
from typing import Any

from ...core.context import RoundEnv
from ...engine import inbox
from ...engine import schedule as _schedule
from ...engine.commit import commit
from ...engine.env import round_env
from ...engine.jit import stage
from ...engine.platform import aggregate
from ...metrics.frame import Frame
from ..world import faults, kinematics, perception
from ..world.environment import Environment
from ..world.search import SearchPlan, dense_jax, search, verlet
from ..world.search.ranges import next_ranges
from .state import SimState, World, evolve


@dataclass(frozen=True, eq=False)
class Spec:
    """The static (Python-level) configuration of a run; part of a compiled JAX program.

    Attributes:
        program: the aggregate program.
        b, n: replicas and devices. h: ring length in ticks. dt: the tick, s.
        schedule: the schedule's kind. p: its firing probability (bernoulli).
        actuation: ``"round"`` or ``"long"``.
        noise, loss, failures: whether each model is on (off: skipped entirely).
        noise_model: ``"pair"`` or ``"position"`` (see :mod:`.perception`).
        environment: the environment (or None).
        record: names of the per-device values to sample. sensors_recorded: those that are
            sensors (taken from the last tick's perception).
        metrics: name → metric function.
        every: ticks per sample.
        plan: the neighbour-search plan (``"exact"`` on numpy).
        all_fire: every device fires in every tick (synchronous rounds at the tick rate, no
            failures, no ``until``): commits skip the per-device selection.
        shard: where a compiled chunk keeps its state (a
            :class:`~macroswarm.engine.sharding.Layout` over several JAX devices), or None.
    """

    program: Callable[[], Any]
    b: int
    n: int
    h: int
    dt: float
    schedule: str
    actuation: str
    noise: bool
    loss: bool
    failures: bool
    environment: Environment | None
    record: tuple[str, ...] = ()
    sensors_recorded: tuple[str, ...] = ()
    metrics: dict[str, Callable[..., Any]] = field(default_factory=dict)
    every: int = 1
    plan: SearchPlan = SearchPlan(1, "exact")
    all_fire: bool = False
    p: float = 0.5
    noise_model: str = "pair"
    shard: Any = None


def make_env(
    spec: Spec, xp: Any, w: World, s: SimState, alive: Any, idx: Any, valid: Any, box: Any
) -> tuple[RoundEnv, dict[str, Any]]:
    """The round environment of tick ``s.tick`` (and the sensors, for recording)."""
    i = s.tick
    t = i * spec.dt
    pos = s.motion.pos
    sensors = dict(w.consts)
    if spec.environment is not None:
        sensors.update(spec.environment.sense(xp, w.env, s.env, pos, t))
    sensors["position"] = (
        perception.sensed_position(xp, pos, w.noise, w.seeds, i, w.ids, w.axes)
        if spec.noise
        else pos
    )
    sensors["velocity"] = s.motion.vel
    shared = sensors["position"] if spec.noise and spec.noise_model == "position" else None
    nv, nd, nat = perception.neighbour_vectors(
        xp, pos, idx, valid, w.noise if spec.noise else None, w.seeds, i, w.ids, w.axes, shared
    )
    env = round_env(
        xp,
        ids=w.ids,
        seeds=w.seeds,
        tick=i,
        time=t,
        last_round=s.clock.last,
        first_dt=w.period[:, None],
        sensors=sensors,
        nbr_vector=nv,
        nbr_valid=valid,
        inbox=box,
        active=alive,
        nbr_distance=nd,
        nbr_at=nat,
    )
    return env, sensors


def links(spec: Spec, xp: Any, w: World, s: SimState, i: Any, pos: Any) -> dict[str, Any]:
    """The network of tick ``i`` at positions ``pos``, from the previous tick's state.

    Who is alive at ``t = i · dt``; the unit-disk slots ``idx``, ``valid`` ``(B, N, K)`` among
    the alive devices; the arrival ticks ``edge`` ``(B, N, K-1)`` carried over from the previous
    slots (``s.links``: ``idx``, ``valid``, ``edge``); and the ring indices ``flat`` and
    ``fresh`` of what each device reads. With a fixed capacity (JAX) also the overflow
    bookkeeping; with the dense search the previous slots and arrival ticks are kept when no
    replica's topology changed (:func:`_dense_links`); with the ``"verlet"`` search the list
    kept in ``s.links.kept`` is read (and rebuilt when stale). Returns the changed fields (of
    :class:`~.state.Links`).
    """
    t = i * spec.dt
    alive = faults.alive_at(xp, w.fail, t) if spec.failures else s.links.alive
    out: dict[str, Any] = {"alive": alive}
    edge = flat = deg = None
    ranges = s.links.ranges if spec.plan.adapt else None
    if spec.plan.method == "exact":
        plan = _replace(spec.plan, capacity=s.links.idx.shape[2])
        idx, valid, _, _ = search(pos, w.radius, alive, plan, ranges)
    else:
        if spec.plan.method == "dense" and s.links.idx.shape[2] == spec.plan.capacity:
            idx, valid, overflow, degree, edge, words, flat, deg = _dense_links(
                spec, xp, s, pos, w.radius, alive, ranges
            )
            if s.links.words is not None:
                out["words"] = words
        elif spec.plan.method == "verlet" and s.links.kept is not None:
            with stage(xp, "search"):
                idx, valid, overflow, degree, edge, kept = verlet.kept_slots(
                    s.links.kept, pos, w.radius, alive, spec.plan,
                    s.links.idx, s.links.valid, s.links.edge, inbox.NEVER, ranges,
                )  # fmt: skip
            out["kept"] = kept
        else:
            with stage(xp, "search"):
                idx, valid, overflow, degree = search(pos, w.radius, alive, spec.plan, ranges)
        out["overflow"] = s.links.overflow | overflow
        # the degree is only trustworthy up to the first overflow (a truncated topology makes
        # the rest of the chunk wrong): the re-allocation sizes itself on that tick's degree
        out["maxdeg"] = xp.where(
            s.links.overflow.any(), s.links.maxdeg, xp.maximum(s.links.maxdeg, degree)
        )
    if edge is None:
        with stage(xp, "carry"):
            edge = inbox.carry_edges(xp, s.links.idx, s.links.valid, s.links.edge, idx, valid)
    with stage(xp, "reading"):
        flat, fresh = inbox.reading(xp, edge, idx, valid, i, spec.h, w.max_age, flat)
    out.update(idx=idx, valid=valid, edge=edge, flat=flat, fresh=fresh)
    if spec.plan.adapt:  # the ranges of the next tick, from this one's degrees
        if deg is None:
            deg = valid.sum(axis=2, dtype=xp.int32) - 1
        r2 = (w.radius * w.radius)[:, None]
        out["ranges"] = next_ranges(xp, s.links.ranges, deg, r2, spec.plan.adapt)
    return out


def _dense_links(
    spec: Spec, xp: Any, s: SimState, pos: Any, radius: Any, alive: Any, ranges: Any = None
) -> tuple:
    """JAX, dense search: ``(idx, valid, overflow, degree, edge, words, flat, deg)``, the previous
    tick's slots and arrival ticks (and with a one-slot ring its ring indices ``flat``, else
    None) kept as they are when no replica's topology changed (then the neighbour bitmasks
    equal the old ones), else the slots picked from the bitmasks and the edges carried over,
    and ``deg`` ``(B, N)`` the neighbours each device holds. The same results either way;
    the selection and the matching (most of a tick's network cost) are skipped while a
    formation holds together.

    The old bitmasks are ``s.links.words`` where the chunk carries them, else rebuilt from the old
    slots. The slots are a function of the bitmasks (truncated alike on an overflow), so equal
    bitmasks mean equal slots either way; carried, they save a pass over the slots a tick.
    """
    import jax

    words, degree = dense_jax.neighbour_words(pos, radius, alive, ranges)
    old = (
        inbox.slot_words(xp, s.links.idx, s.links.valid) if s.links.words is None else s.links.words
    )
    same = xp.array_equal(words, old)

    # a loop of zero or one pass rather than a conditional: a conditional's branch that hands
    # its operands back is compiled to copies of them (the slots and arrival ticks, every
    # tick), a loop's carry is updated in place
    def changed(c: tuple) -> tuple:
        _, idx0, valid0, edge0, flat = c
        idx, valid, _, _ = dense_jax.slots_of(words, degree, spec.plan.capacity)
        edge = inbox.carry_edges(xp, idx0, valid0, edge0, idx, valid, changed=True)
        if flat is not None:  # one ring slot: the ring indices follow from the slots alone
            flat = inbox.ring_rows(xp, idx, flat.dtype)
        return xp.asarray(False), idx, valid, edge, flat

    flat = s.links.flat if spec.h == 1 else None
    _, idx, valid, edge, flat = jax.lax.while_loop(
        lambda c: c[0], changed, (~same, s.links.idx, s.links.valid, s.links.edge, flat)
    )
    overflow = xp.any(degree > spec.plan.capacity - 1, axis=1)
    # the neighbours each device holds, int32 (``valid``'s count less the device itself, as
    # the slots take the lowest min(degree, K - 1) ids), without a pass over the slots
    deg = xp.minimum(degree, spec.plan.capacity - 1).astype(xp.int32)
    return idx, valid, overflow, xp.max(degree), edge, words, flat, deg


def step(spec: Spec, xp: Any, w: World, s: SimState) -> tuple[SimState, dict[str, Any]]:
    """Advance the world by one tick; returns ``(state', record)``.

    ``record`` holds this tick's values of the names in ``spec.record`` (and ``alive``).
    """
    i = s.tick
    t = i * spec.dt

    # 1. failures and topology: computed at the end of the previous tick (see links)
    alive, idx, valid = s.links.alive, s.links.idx, s.links.valid
    state = s.memory.state
    if spec.failures:
        state = {p: e._replace(alive=e.alive & alive) for p, e in state.items()}
    # a device sends only in the rounds it computes (alive): see RingInbox's senders_active
    box = inbox.RingInbox(s.memory.ring, s.links.flat, s.links.fresh, senders_active=True)

    # 2. rounds
    due, nxt = _schedule.advance(
        xp, spec.schedule, s.clock.next, w.phase, i, spec.dt, w.seeds, w.ids, w.period,
        p=spec.p, mask=w.mask,
    )  # fmt: skip
    fire = due & alive & (s.clock.next < w.until)

    # 3.-4. perception and the platform round (evaluate, check, split, commit where fired)
    with stage(xp, "perception"):
        env, sensors = make_env(spec, xp, w, s, alive, idx, valid, box)
    pos = s.motion.pos
    fired = None if spec.all_fire else fire  # None: fire is all true (no (B, N) selections)
    with stage(xp, "round"):
        r = aggregate(spec.program, env, state, fire=fired)
    vel = r.velocity
    goal = s.motion.goal
    nonfinite, bad_tick, bad = s.counters.nonfinite, s.counters.bad_tick, s.counters.bad
    if vel is not None:
        clamped, broken = kinematics.clamp_checked(xp, vel, w.max_speed)
        if fired is not None:
            broken = broken & fired
        n_bad = broken.sum(axis=1)
        first = (bad_tick < 0) & (n_bad > 0)
        nonfinite = nonfinite + n_bad
        bad_tick = xp.where(first, i, bad_tick)
        bad = xp.where(first[:, None], broken, bad)
        goal = commit(xp, fired, clamped, goal)
    state = r.state
    outs = commit(xp, fired, r.others, s.memory.out) if r.others else s.memory.out
    held = {
        k: commit(xp, fired, xp.asarray(r.actuators[k], dtype=a.dtype), a)
        for k, a in s.motion.acts.items()
    }
    last = commit(xp, fired, env.time, s.clock.last)

    # 5. network
    lossless = spec.h == 1 and not spec.loss
    with stage(xp, "network"):
        ring = inbox.write_ring(
            xp, s.memory.ring, r.export, i % spec.h, fired if lossless else None
        )
        edge, sent, delivered = inbox.deliver(  # fired None: no gather of the senders' flags
            xp, s.links.edge, idx, valid, fired, i, w.seeds, w.ids, w.loss if spec.loss else None
        )

    # 6. actuation, and the next tick's network
    ok = kinematics.valid_goal(xp, spec.actuation, last, t, w.period, spec.dt) & alive
    v = kinematics.hold(xp, goal, ok)
    env_state = s.env
    if spec.environment is not None:
        applied = {k: kinematics.hold(xp, a, ok) for k, a in held.items()}
        env_state = spec.environment.act(xp, w.env, env_state, pos, alive, applied, t)
    pos2 = kinematics.integrate(xp, pos, v, spec.dt)
    new = evolve(
        s,
        tick=i + 1,
        pos=pos2,
        vel=v,
        goal=goal,
        acts=held,
        last=last,
        rounds=s.clock.rounds + fire,
        next=nxt,
        state=state,
        ring=ring,
        out=outs,
        env=env_state,
        sent=s.counters.sent + sent,
        delivered=s.counters.delivered + delivered,
        nonfinite=nonfinite,
        bad_tick=bad_tick,
        bad=bad,
    )
    # the next tick's network, from the positions it will start at: computed here so that it
    # reaches that tick as loop-carried arrays (XLA would otherwise fuse the neighbour search
    # into every consumer of the slots and recompute it per element)
    with stage(xp, "links"):
        new = evolve(new, **links(spec, xp, w, evolve(s, edge=edge), i + 1, pos2))
    values = {
        "velocity": v,
        "goal": goal,
        "fired": fire,
        "rounds": new.clock.rounds,
        "neighbours": valid.sum(axis=2) - 1,
        "alive": alive,
        **held,
        **outs,
    }
    rec = {name: values[name] for name in spec.record if name not in spec.sensors_recorded}
    rec.update({name: sensors[name] for name in spec.sensors_recorded})
    rec["alive"] = alive
    return new, rec


def sample(spec: Spec, xp: Any, w: World, s: SimState, rec: dict) -> dict[str, Any]:
    """The sample after a tick: positions, alive, recorded values and metrics ``(B,)``."""
    t = s.tick * spec.dt
    outputs = {k: rec[k] for k in spec.record}
    env = spec.environment.frame(xp, w.env, s.env, t) if spec.environment is not None else {}
    seen = (s.motion.pos, s.motion.vel, rec["alive"], outputs, env)
    if spec.shard is not None and spec.metrics:  # (each metric reduces the whole swarm)
        seen = spec.shard.whole(seen)
    frame = Frame(
        positions=seen[0], velocity=seen[1], alive=seen[2], outputs=seen[3], env=seen[4], time=t
    )
    metrics = {}
    for name, fn in spec.metrics.items():
        m = xp.asarray(fn(frame, xp))
        if m.ndim == 0:
            m = xp.broadcast_to(m, (spec.b,))
        if tuple(m.shape) != (spec.b,):
            raise ValueError(
                f"metric {name!r} returned shape {tuple(m.shape)}; a metric gives one value per "
                f"replica, shape (B,) = ({spec.b},) (reduce over devices, e.g. .mean(axis=1))"
            )
        metrics[name] = m
    return {
        "positions": s.motion.pos,
        "alive": rec["alive"],
        "outputs": outputs,
        "metrics": metrics,
    }
