"""One tick of the world, written once for numpy and JAX (``xp``), and the sample taken from it.

Order of a tick ``i`` at time ``t = i · dt``:

1. failures and topology, as computed at the end of tick ``i - 1`` (:func:`links`): who is
   alive (removed devices lose their state: they come back fresh); unit-disk neighbours of
   the alive devices at their true positions; per-edge arrival ticks carried over from the
   previous topology;
2. rounds: who fires in ``[t, t + dt)``;
3. perception: sensed position and neighbour vectors (with noise), environment sensors;
4. the program is evaluated for every device; the devices that fire commit their state,
   export, outputs and actuation goals; the others keep theirs;
5. network: this tick's exports enter the ring; every fired sender's export is delivered to
   each neighbour unless lost (read from tick ``i + 1`` on);
6. actuation: valid goals are applied (clamped), the environment reacts to the actuators, and
   positions are integrated: ``p ← p + v · dt``; then the network of tick ``i + 1`` is
   computed from the new positions (:func:`links`).

The carry is a dict (a pytree) of arrays; the static configuration is a :class:`Spec`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.context import RoundEnv
from ..core.round import evaluate
from . import faults, inbox, kinematics, perception, rounds, topology
from .engine import tree_replace, tree_where
from .environment import Environment
from .recording import Frame

BUILTIN_RECORDS = ("velocity", "goal", "fired", "rounds", "neighbours", "alive")


@dataclass(frozen=True, eq=False)
class Spec:
    """The static (Python-level) configuration of a run; part of a compiled JAX program.

    Attributes:
        program: the aggregate program.
        b, n: replicas and devices. h: ring length in ticks. dt: the tick, s.
        rounds: the round kind. actuation: ``"round"`` or ``"long"``.
        noise, loss, failures: whether each model is on (off: skipped entirely).
        noise_model: ``"pair"`` or ``"position"`` (see :mod:`.perception`).
        environment: the environment (or None).
        record: names of the per-device values to sample. sensors_recorded: those that are
            sensors (taken from the last tick's perception).
        metrics: name → metric function.
        every: ticks per sample.
        plan: the JAX neighbour-search plan (None on numpy).
        all_fire: every device fires in every tick (synchronous rounds at the tick rate, no
            failures, no ``until``): commits skip the per-device selection.
    """

    program: Callable[[], Any]
    b: int
    n: int
    h: int
    dt: float
    rounds: str
    actuation: str
    noise: bool
    loss: bool
    failures: bool
    environment: Environment | None
    record: tuple[str, ...]
    sensors_recorded: tuple[str, ...]
    metrics: dict[str, Callable[..., Any]] = field(default_factory=dict)
    every: int = 1
    plan: topology.Plan | None = None
    all_fire: bool = False
    noise_model: str = "pair"


def make_env(
    spec: Spec, xp: Any, static: dict, carry: dict, alive: Any, idx: Any, valid: Any, box: Any
) -> tuple[RoundEnv, dict[str, Any]]:
    """The round environment of tick ``carry["i"]`` (and the sensors, for recording)."""
    i = carry["i"]
    t = i * spec.dt
    pos = carry["pos"]
    ids, seeds = static["ids"], static["seeds"]
    sensors = dict(static["consts"])
    if spec.environment is not None:
        sensors.update(spec.environment.sense(xp, static["env"], carry["env"], pos, t))
    sensors["position"] = (
        perception.sensed_position(xp, pos, static["noise"], seeds, i, ids, static["axes"])
        if spec.noise
        else pos
    )
    sensors["velocity"] = carry["vel"]
    shared = sensors["position"] if spec.noise and spec.noise_model == "position" else None
    nv, nd = perception.neighbour_vectors(
        xp,
        pos,
        idx,
        valid,
        static["noise"] if spec.noise else None,
        seeds,
        i,
        ids,
        static["axes"],
        shared,
    )
    last = carry["last"]
    period = static["period"][:, None]
    env = RoundEnv(
        xp=xp,
        ids=ids,
        seed=seeds,
        tick=i,
        time=xp.zeros(ids.shape) + t,
        dt=xp.where(last > -np.inf, t - last, period),
        sensors=sensors,
        nbr_vector=nv,
        nbr_valid=valid,
        inbox=box,
        active=alive,
        nbr_distance=nd,
    )
    return env, sensors


def links(spec: Spec, xp: Any, static: dict, carry: dict, i: Any, pos: Any) -> dict[str, Any]:
    """The network of tick ``i`` at positions ``pos``, from the previous tick's carry.

    Who is alive at ``t = i · dt``; the unit-disk slots ``idx``, ``valid`` ``(B, N, K)`` among
    the alive devices; the arrival ticks ``edge`` ``(B, N, K-1)`` carried over from the previous
    slots (``carry["idx"]``, ``carry["valid"]``, ``carry["edge"]``); and the ring indices
    ``flat`` and ``fresh`` of what each device reads. On JAX also the overflow bookkeeping of
    the fixed-capacity search.
    """
    t = i * spec.dt
    alive = faults.alive_at(xp, static["fail"], t) if spec.failures else carry["alive"]
    out: dict[str, Any] = {"alive": alive}
    if xp is np:
        idx, valid, _ = topology.search_numpy(pos, static["radius"], alive, carry["idx"].shape[2])
    else:
        idx, valid, overflow, degree = topology.search_jax(pos, static["radius"], alive, spec.plan)
        out["overflow"] = carry["overflow"] | overflow
        # the degree is only trustworthy up to the first overflow (a truncated topology makes
        # the rest of the chunk wrong): the re-allocation sizes itself on that tick's degree
        out["maxdeg"] = xp.where(
            carry["overflow"].any(), carry["maxdeg"], xp.maximum(carry["maxdeg"], degree)
        )
        if spec.plan.method == "cells":
            p = xp.where(alive[..., None], pos, pos[0, 0]).reshape(-1, 3)
            out["lo"] = xp.minimum(carry["lo"], p.min(axis=0))
            out["hi"] = xp.maximum(carry["hi"], p.max(axis=0))
    edge = inbox.carry_edges(xp, carry["idx"], carry["valid"], carry["edge"], idx, valid)
    flat, fresh = inbox.reading(xp, edge, idx, valid, i, spec.h, static["max_age"])
    out.update(idx=idx, valid=valid, edge=edge, flat=flat, fresh=fresh)
    return out


def step(spec: Spec, xp: Any, static: dict, carry: dict) -> tuple[dict, dict]:
    """Advance the world by one tick; returns ``(carry', record)``.

    ``record`` holds this tick's values of the names in ``spec.record`` (and ``alive``).
    """
    i = carry["i"]
    t = i * spec.dt
    ids, seeds = static["ids"], static["seeds"]

    # 1. failures and topology: computed at the end of the previous tick (see links)
    alive, idx, valid = carry["alive"], carry["idx"], carry["valid"]
    state = carry["state"]
    if spec.failures:
        state = {p: {**e, "alive": e["alive"] & alive} for p, e in state.items()}
    box = inbox.RingInbox(carry["ring"], carry["flat"], carry["fresh"])

    # 2. rounds
    due, nxt = rounds.advance(
        xp, spec.rounds, carry["next"], static["phase"], i, spec.dt, seeds, ids, static["period"]
    )
    fire = due & alive & (carry["next"] < static["until"])

    # 3.-4. perception and the program
    env, sensors = make_env(spec, xp, static, carry, alive, idx, valid, box)
    pos = carry["pos"]
    out, ex2, st2 = evaluate(spec.program, env, state)
    vel, acts, others = kinematics.split_outputs(out)
    goal = carry["goal"]
    if spec.all_fire:  # fire is all true: commit everything (no (B, N) selections)
        state = tree_replace(xp, st2, state)
        outs = tree_replace(xp, others, carry["out"]) if others else carry["out"]
        if vel is not None:
            goal = tree_replace(xp, kinematics.clamp(xp, vel, static["max_speed"]), goal)
        held = {k: tree_replace(xp, acts[k], a) for k, a in carry["acts"].items()}
        last = xp.full(carry["last"].shape, t)
    else:
        state = tree_where(xp, fire, st2, state)
        outs = tree_where(xp, fire, others, carry["out"]) if others else carry["out"]
        if vel is not None:
            goal = xp.where(fire[..., None], kinematics.clamp(xp, vel, static["max_speed"]), goal)
        held = {
            k: xp.where(fire.reshape(fire.shape + (1,) * (a.ndim - 2)), acts[k].astype(a.dtype), a)
            for k, a in carry["acts"].items()
        }
        last = xp.where(fire, t, carry["last"])

    # 5. network
    lossless = spec.h == 1 and not spec.loss
    ring = inbox.write_ring(
        xp, carry["ring"], ex2, i % spec.h, fire if lossless and not spec.all_fire else None
    )
    edge, sent, delivered = inbox.deliver(
        xp, carry["edge"], idx, valid, fire, i, seeds, ids, static["loss"] if spec.loss else None
    )

    # 6. actuation, and the next tick's network
    ok = kinematics.valid_goal(xp, spec.actuation, last, t, static["period"], spec.dt) & alive
    v = kinematics.hold(xp, goal, ok)
    env_state = carry["env"]
    if spec.environment is not None:
        applied = {k: kinematics.hold(xp, a, ok) for k, a in held.items()}
        env_state = spec.environment.act(xp, static["env"], env_state, pos, alive, applied, t)
    pos2 = kinematics.integrate(xp, pos, v, spec.dt)
    new = {
        **carry,
        "i": i + 1,
        "pos": pos2,
        "vel": v,
        "goal": goal,
        "acts": held,
        "last": last,
        "rounds": carry["rounds"] + fire,
        "next": nxt,
        "state": state,
        "ring": ring,
        "out": outs,
        "env": env_state,
        "sent": carry["sent"] + sent,
        "delivered": carry["delivered"] + delivered,
    }
    # the next tick's network, from the positions it will start at: computed here so that it
    # reaches that tick as loop-carried arrays (XLA would otherwise fuse the neighbour search
    # into every consumer of the slots and recompute it per element: measured 9 ms of 38 ms)
    new.update(links(spec, xp, static, {**carry, "edge": edge}, i + 1, pos2))
    values = {
        "velocity": v,
        "goal": goal,
        "fired": fire,
        "rounds": new["rounds"],
        "neighbours": valid.sum(axis=2) - 1,
        "alive": alive,
        **held,
        **outs,
    }
    rec = {name: values[name] for name in spec.record if name not in spec.sensors_recorded}
    rec.update({name: sensors[name] for name in spec.sensors_recorded})
    rec["alive"] = alive
    return new, rec


def sample(spec: Spec, xp: Any, static: dict, carry: dict, rec: dict) -> dict[str, Any]:
    """The sample after a tick: positions, alive, recorded values and metrics."""
    t = carry["i"] * spec.dt
    outputs = {k: rec[k] for k in spec.record}
    env = (
        spec.environment.frame(xp, static["env"], carry["env"], t)
        if spec.environment is not None
        else {}
    )
    frame = Frame(
        positions=carry["pos"],
        velocity=carry["vel"],
        alive=rec["alive"],
        outputs=outputs,
        env=env,
        time=t,
    )
    metrics = {}
    for name, fn in spec.metrics.items():
        m = xp.asarray(fn(frame, xp))
        if m.ndim == 0:
            m = xp.broadcast_to(m, (spec.b,))
        metrics[name] = m
    return {
        "positions": carry["pos"],
        "alive": rec["alive"],
        "outputs": outputs,
        "metrics": metrics,
    }
