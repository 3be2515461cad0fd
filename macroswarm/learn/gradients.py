"""Gradients through a whole simulated run: :func:`value_and_grad` and the :class:`Rollout`.

``vg = value_and_grad(make, objective, duration)`` differentiates
``objective(rollout(make(theta), duration))`` with respect to ``theta`` (a pytree of floats) by
reverse mode through every tick of the JAX :class:`~macroswarm.sim.Simulation`:
the program, perception, kinematics (``p ← p + v·dt`` with the speed clamp) and the metrics.

``make(theta)`` is called twice per compiled shape: once with concrete values, whose
:meth:`Simulation.init` gives the run's world and first state (they do not depend on
``theta``: the first state is built from the program's structure and the deployment), and once
with JAX tracers, whose :meth:`Simulation.pure_step` is scanned. ``theta`` must therefore reach
the *program* (a captured value, e.g. ``separation(v, q) * theta["w"]``) and may reach the
metrics and the objective, but not the Simulation's own settings (``radius``, ``max_speed``,
``params=``, ...): those are checked on the host as numpy values and are refused here with an
error saying so.

Memory: the ticks are an outer ``lax.scan`` over chunks of ``chunk`` samples, each chunk
``jax.checkpoint``-ed, so the backward pass keeps one state per chunk and recomputes the
ticks of one chunk at a time — ``O(S/c + c)`` states for ``S`` samples, not the whole tape.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core import backend as _backend
from ..metrics import Frame
from ..sim import SimState, Simulation, World

Metric = Callable[[Frame, Any], Any]


class GradientError(ValueError):
    """A run that cannot be differentiated as asked (what was wrong and what would work)."""


@dataclass(frozen=True)
class Rollout:
    """What an objective reads of a differentiated run.

    Attributes:
        times: ``(S,)`` the sample times, s (``every · dt`` apart, the first at ``every · dt``).
        metrics: name → ``(S, B)`` each metric at each sample (JAX arrays, carry gradients).
        final: the :class:`~macroswarm.sim.SimState` after the last tick
            (``final.motion.pos`` ``(B, N, 3)`` m, ``final.motion.vel`` ``(B, N, 3)`` m/s,
            ``final.memory.out`` the program's named outputs, ``final.links.alive``
            ``(B, N)``).
        positions: ``(S, B, N, 3)`` true positions at each sample, m (only with
            ``record_positions=True``, else None).
        overflow: scalar bool, the fixed neighbour capacity was too small at some tick (the
            run is then not the simulator's; :func:`value_and_grad` refuses it).
    """

    times: Any
    metrics: dict[str, Any]
    final: SimState
    positions: Any = None
    overflow: Any = False


def frame_of(state: SimState, dt: float) -> Frame:
    """The :class:`~macroswarm.metrics.Frame` a metric sees of ``state`` (true positions,
    applied velocities, the program's last committed outputs, time ``tick · dt`` s)."""
    return Frame(
        positions=state.motion.pos,
        velocity=state.motion.vel,
        alive=state.links.alive,
        outputs=dict(state.memory.out),
        env=dict(state.env),
        time=state.tick * dt,
    )


def _from_a_tracer(e: BaseException) -> bool:
    """Whether ``e`` (or what it was raised from or while handling) is JAX refusing to make a
    tracer a concrete value (a host-side check of a setting turns it into a ValueError)."""
    import jax

    kinds = (jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError)
    seen: set[int] = set()
    cur: BaseException | None = e
    while cur is not None and id(cur) not in seen:
        seen.add(id(cur))
        if isinstance(cur, kinds) or "Tracer" in str(cur):
            return True
        cur = cur.__cause__ or cur.__context__
    return False


def _concrete(theta: Any) -> Any:
    import jax

    return jax.tree_util.tree_map(lambda a: np.asarray(a, dtype=np.float64), theta)


def _check_sim(sim: Any) -> Simulation:
    if not isinstance(sim, Simulation):
        raise GradientError(f"make(theta) must return a Simulation, got {type(sim).__name__}")
    if sim.backend != "jax":
        raise GradientError(
            f"make(theta) must return a Simulation with backend='jax' to differentiate it, "
            f"got backend={sim.backend!r}"
        )
    return sim


def rollout_fn(
    make: Callable[[Any], Simulation],
    duration: float,
    *,
    metrics: Mapping[str, Metric] | None = None,
    every: int = 1,
    chunk: int | None = None,
    record_positions: bool = False,
    example: Any,
) -> tuple[Callable[[Any, World, SimState], Rollout], World, SimState]:
    """``(run, world, state0)``: ``run(theta, world, state0)`` is the pure, traceable run of
    ``make(theta)`` for ``duration`` s (a :class:`Rollout`); ``world``, ``state0`` come from
    ``make(example)`` (concrete). ``every``: ticks per sample; ``chunk``: samples per
    checkpointed chunk (default ``≈ √S``)."""
    import jax
    import jax.numpy as jnp

    metrics = dict(metrics or {})
    for name, fn in metrics.items():
        if not callable(fn):
            raise GradientError(f"metric {name!r} must be a function (frame, xp) -> (B,)")
    sim0 = _check_sim(make(_concrete(example)))
    dt = sim0.dt
    ticks = round(float(duration) / dt)
    if not (duration > 0 and math.isclose(ticks * dt, duration, rel_tol=1e-9)):
        raise GradientError(
            f"duration must be a positive multiple of dt = {dt:g} s, got {duration}"
        )
    if not (isinstance(every, int) and every >= 1 and ticks % every == 0):
        raise GradientError(
            f"every must be a whole number of ticks >= 1 dividing the run's {ticks} ticks, "
            f"got {every!r}"
        )
    samples = ticks // every
    size = max(1, round(math.sqrt(samples))) if chunk is None else int(chunk)
    if size < 1:
        raise GradientError(f"chunk must be >= 1 samples, got {chunk!r}")
    size = min(size, samples)
    full, rest = divmod(samples, size)
    world, state0 = sim0.init(duration)

    def run(theta: Any, w: World, s0: SimState) -> Rollout:
        try:
            sim = _check_sim(make(theta))
        except Exception as e:
            if not _from_a_tracer(e):
                raise
            raise GradientError(
                "theta reached a Simulation setting (radius, max_speed, params=, sensors=, ...) "
                "or a Python condition: those are checked on the host and carry no gradient. "
                "Use theta inside the program (a captured value such as separation(v, q) * "
                f"theta['w']) or in the metrics and the objective. ({type(e).__name__})"
            ) from e
        step = sim.pure_step(s0)

        def sample(s: SimState, _: Any) -> tuple[SimState, Any]:
            def tick(c: SimState, _: Any) -> tuple[SimState, None]:
                return step(w, c), None

            if every == 1:
                s = step(w, s)
            else:
                s, _ = jax.lax.scan(tick, s, None, length=every)
            frame = frame_of(s, dt)
            rec = {k: jnp.asarray(fn(frame, jnp), dtype=jnp.float64) for k, fn in metrics.items()}
            out = (rec, s.motion.pos if record_positions else None, s.links.overflow)
            return s, out

        def block(s: SimState, n: int) -> tuple[SimState, Any]:
            return jax.checkpoint(lambda c: jax.lax.scan(sample, c, None, length=n))(s)

        def chunk_body(s: SimState, _: Any) -> tuple[SimState, Any]:
            return block(s, size)

        s, parts = jax.lax.scan(chunk_body, s0, None, length=full)
        parts = jax.tree_util.tree_map(lambda a: a.reshape((full * size,) + a.shape[2:]), parts)
        if rest:
            s, tail = block(s, rest)
            parts = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), parts, tail)
        rec, pos, over = parts
        times = jnp.arange(1, samples + 1) * (every * dt)
        over = jnp.any(over) | jnp.any(s.links.overflow)
        return Rollout(times=times, metrics=rec, final=s, positions=pos, overflow=over)

    return run, world, state0


MODES = ("auto", "forward", "reverse")
"""How :func:`value_and_grad` differentiates: ``"forward"`` (one JVP per scalar of theta, all
in one batched pass: memory independent of the duration, compiles ~3x faster), ``"reverse"``
(one backward pass through checkpointed chunks, for many parameters) or ``"auto"``
(forward up to :data:`FORWARD_MAX` scalars, else reverse)."""

FORWARD_MAX = 8
"""``"auto"`` differentiates forward for a theta of at most this many scalars."""


def value_and_grad(
    make: Callable[[Any], Simulation],
    objective: Callable[[Rollout], Any],
    duration: float,
    *,
    metrics: Mapping[str, Metric] | None = None,
    every: int = 1,
    chunk: int | None = None,
    record_positions: bool = False,
    mode: str = "auto",
) -> Callable[[Any], tuple[Any, Any]]:
    """Value and gradient of ``objective`` over a run of ``make(theta)``, as a function of theta.

    Args:
        make: ``theta -> Simulation`` (``backend="jax"``) whose program uses ``theta``, a
            pytree of floats (see the module docstring for where theta may go).
        objective: ``Rollout -> scalar`` (e.g. ``lambda r: r.metrics["order"][-1].mean()``).
        duration: simulated seconds (a whole number of ticks).
        metrics: name → ``fn(frame, xp) -> (B,)`` evaluated every ``every`` ticks into
            ``Rollout.metrics`` ``(S, B)``; use the differentiable ones of
            :mod:`macroswarm.learn.objectives` where a gradient must flow.
        every: ticks per sample. chunk: samples per checkpointed chunk (default ``≈ √S``).
        record_positions: keep ``(S, B, N, 3)`` positions in the rollout.
        mode: ``"auto"``, ``"forward"`` or ``"reverse"`` (see :data:`MODES`).
    Returns:
        ``vg(theta) -> (value, grad)``: a float64 scalar and a pytree like ``theta``; compiled
        once per theta structure.
    Raises:
        GradientError: on a bad setting, theta reaching a host-checked setting, or a
            neighbour capacity too small for the run (pass ``capacity=`` to the Simulation).

    Example:
        >>> vg = value_and_grad(make, lambda r: r.metrics["order"][-1].mean(), 30.0,
        ...                     metrics={"order": order})          # doctest: +SKIP
        >>> value, grad = vg({"alpha": 0.3})                      # doctest: +SKIP
    """
    _backend.get("jax")  # 64-bit mode before any theta is made an array
    import jax
    import jax.numpy as jnp
    from jax.flatten_util import ravel_pytree

    if mode not in MODES:
        raise GradientError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    compiled: dict[Any, tuple[Callable, World, SimState]] = {}

    def vg(theta: Any) -> tuple[Any, Any]:
        theta = jax.tree_util.tree_map(lambda a: jnp.asarray(a, jnp.float64), theta)
        leaves = jax.tree_util.tree_leaves(theta)
        if not leaves:
            raise GradientError("theta holds no number to differentiate by")
        key = jax.tree_util.tree_structure(theta), tuple(np.shape(a) for a in leaves)
        if key not in compiled:
            compiled[key] = _compile(theta)
        fn, world, state0 = compiled[key]
        value, grad, over = fn(theta, world, state0)
        if bool(over):
            raise GradientError(
                "the neighbour capacity was too small for this run (a device had more "
                "neighbours than slots): pass a larger capacity= (up to the number of devices) "
                "to the Simulation that make(theta) builds"
            )
        return value, grad

    def _compile(theta: Any) -> tuple[Callable, World, SimState]:
        run, world, state0 = rollout_fn(
            make,
            duration,
            metrics=metrics,
            every=every,
            chunk=chunk,
            record_positions=record_positions,
            example=theta,
        )

        def scalar(th: Any, w: World, s0: SimState) -> tuple[Any, Any]:
            res = run(th, w, s0)
            value = jnp.asarray(objective(res), jnp.float64)
            if value.shape != ():
                raise GradientError(
                    f"objective must return a scalar, got shape {value.shape} (take a mean "
                    "over the replicas, e.g. r.metrics['order'][-1].mean())"
                )
            return value, res.overflow

        flat, unravel = ravel_pytree(theta)
        forward = mode == "forward" or (mode == "auto" and flat.size <= FORWARD_MAX)
        if forward:

            def fwd(th: Any, w: World, s0: SimState) -> tuple[Any, Any, Any]:
                x, _ = ravel_pytree(th)

                def f(x: Any) -> tuple[Any, Any]:
                    return scalar(unravel(x), w, s0)

                def one(t: Any) -> tuple[Any, Any, Any]:
                    return jax.jvp(f, (x,), (t,), has_aux=True)

                value, dirs, over = jax.vmap(one)(jnp.eye(x.size, dtype=x.dtype))
                return value[0], unravel(dirs), over[0]

            return jax.jit(fwd), world, state0

        rev = jax.value_and_grad(scalar, has_aux=True)

        def back(th: Any, w: World, s0: SimState) -> tuple[Any, Any, Any]:
            (value, over), grad = rev(th, w, s0)
            return value, grad, over

        return jax.jit(back), world, state0

    return vg


__all__ = [
    "FORWARD_MAX",
    "MODES",
    "GradientError",
    "Rollout",
    "frame_of",
    "rollout_fn",
    "value_and_grad",
]
