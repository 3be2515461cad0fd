"""Tuning a scenario's parameters by gradient through its runs (``macroswarm tune``).

:func:`tune` minimises a loss built from one of the scenario's metrics — its *settled value*,
the mean over the last :data:`SETTLED` of the samples and over the B seeds run as one batch —
with Adam (optax) on the parameters mapped to ``[0, 1]`` (``x = lo + (hi − lo)·u``, ``u``
clipped back into ``[0, 1]`` after each step), or evaluates a grid of the same number of runs
(``method="grid"``) for comparison. The objective ``METRIC[:GOAL]``: ``GOAL`` is ``min``
(default), ``max`` or a number (the loss is then ``(metric − target)²``).

A parameter is tunable when it reaches the scenario's *program* only, as a float: the build is
called with a JAX tracer in its place, and a parameter the Simulation checks on the host
(``radius``, ``max_speed``, the lattice), uses in a Python condition, or that is an int, a bool
or a choice (structural) is refused with the reason (docs/learn.md lists them).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..experiments.runs.run import RunConfigError, prepare
from . import objectives
from .gradients import GradientError, Rollout, value_and_grad

SETTLED = 0.2
"""The fraction of the run's last samples whose mean is the metric's settled value."""

METHODS = ("adam", "grid")

_COMPILED: dict[tuple, Any] = {}
"""The last few gradient functions (a tune of the same scenario, parameters and metric — as
Adam then a grid of the same setting — compiles once)."""


class TuneError(RunConfigError):
    """Bad input to :func:`tune` (the command prints it and exits 2)."""


@dataclass(frozen=True)
class Objective:
    """``METRIC[:GOAL]``: the metric's name and ``"min"``, ``"max"`` or a target number."""

    metric: str
    goal: str | float = "min"

    @classmethod
    def parse(cls, text: str) -> Objective:
        """``"order:max"``, ``"nearest:20"``, ``"slot_error"`` → an Objective."""
        name, sep, goal = text.partition(":")
        name, goal = name.strip(), goal.strip()
        if not name or (sep and not goal):
            raise TuneError(
                f"--objective {text!r}: expected METRIC[:min|max|TARGET], e.g. order:max"
            )
        if not sep or goal in ("min", "max"):
            return cls(name, goal or "min")
        try:
            target = float(goal)
        except ValueError:
            raise TuneError(
                f"--objective {text!r}: the goal must be min, max or a number, got {goal!r}"
            ) from None
        if not math.isfinite(target):
            raise TuneError(f"--objective {text!r}: the target must be finite")
        return cls(name, target)

    def loss(self, value: Any) -> Any:
        """The loss to minimise from the settled metric value."""
        if self.goal == "min":
            return value
        if self.goal == "max":
            return -value
        return (value - self.goal) ** 2

    def slope(self, value: float) -> float:
        """``dloss/dmetric`` at ``value``."""
        if self.goal == "min":
            return 1.0
        if self.goal == "max":
            return -1.0
        return 2.0 * (value - float(self.goal))

    def text(self) -> str:
        return f"{self.metric}:{self.goal}"


def parse_range(text: str) -> tuple[str, float, float]:
    """``"alpha=0.1..0.9"`` → ``("alpha", 0.1, 0.9)`` (TuneError if malformed or empty)."""
    name, sep, rng = text.partition("=")
    lo_s, dots, hi_s = rng.partition("..")
    try:
        if not (sep and dots and name.strip()):
            raise ValueError
        lo, hi = float(lo_s), float(hi_s)
    except ValueError:
        raise TuneError(
            f"--param {text!r}: expected NAME=LO..HI, e.g. --param alpha=0.1..0.9"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise TuneError(f"--param {text!r}: need finite LO < HI")
    return name.strip(), lo, hi


@dataclass
class TuneResult:
    """What :func:`tune` did: one row per step (``rows``) and the best point.

    Attributes:
        rows: ``{"step", "params": {name: value}, "metric", "loss", "gradient": {name: dL/dx}
            (adam), "wall_s"}`` per run, in order.
        best: the row of the lowest loss. reached_at: the first step (1-based: runs) whose
            metric is within ``tolerance`` of the target (None: not asked, or not reached).
        config: the resolved settings (JSON-able).
    """

    rows: list[dict[str, Any]]
    best: dict[str, Any]
    reached_at: int | None
    config: dict[str, Any] = field(default_factory=dict)


def _metric_for_gradient(name: str, metrics: Mapping[str, Any], sim: Any) -> Callable:
    """The scenario's metric ``name`` or its differentiable twin (same value, finite gradient)."""
    if name in objectives.DIFFERENTIABLE:
        return objectives.DIFFERENTIABLE[name]
    if name == "slot_error" and "leader" in sim.consts:
        leader = int(np.argmax(np.asarray(sim.consts["leader"])[0]))
        return objectives.slot_error(leader)
    return metrics[name]


RUN_STRUCTURE = ("record_every", "failure_at", "failure_fraction")
"""Float parameters that shape the run (its sampling, its failure events), not the program."""


def _tunable(sc: Any, name: str) -> None:
    if name in RUN_STRUCTURE:
        raise TuneError(
            f"--param {name}: it shapes the run (sampling, failure events), not a value the "
            "program computes with; it carries no gradient and cannot be tuned"
        )
    p = sc.params.get(name)
    if p is None:
        raise TuneError(
            f"scenario {sc.name!r} has no parameter {name!r}; its float parameters: "
            + ", ".join(k for k, q in sc.params.items() if q.type is float)
        )
    if p.type is not float or p.choices is not None:
        raise TuneError(
            f"--param {name}: a {p.type.__name__} parameter{' with choices' if p.choices else ''}"
            " is structural (it changes the program or the swarm, not a value in it); only "
            "float parameters can be tuned"
        )


def tune(
    scenario: str,
    ranges: Sequence[tuple[str, float, float]],
    objective: Objective,
    *,
    steps: int,
    seeds: int,
    method: str = "adam",
    sets: Mapping[str, Any] | None = None,
    duration: float | None = None,
    seed: int = 0,
    learning_rate: float = 0.1,
    start: Mapping[str, float] | None = None,
    tolerance: float | None = None,
    progress: Callable[[int, int, dict[str, Any]], None] | None = None,
) -> TuneResult:
    """Tune ``ranges`` of ``scenario`` (see the module docstring).

    Args:
        scenario: a scenario name (``macroswarm list``) or file.
        ranges: ``(name, lo, hi)`` per tuned float parameter.
        objective: the metric and its goal.
        steps: Adam steps, or grid points (the budget in runs; each of ``seeds`` replicas).
        seeds: B, replicas per run (seeds ``seed .. seed + B − 1``).
        method: ``"adam"`` or ``"grid"`` (``⌊steps^(1/d)⌋`` points per axis).
        sets: fixed parameter values. duration: simulated s (default the scenario's).
        learning_rate: Adam's, in the ``[0, 1]`` units.
        start: the first point (default the middle of each range).
        tolerance: with a target, the step at which ``|metric − target| ≤ tolerance`` is
            ``reached_at``.
        progress: called as ``progress(step, steps, row)`` after each run.
    """
    import jax.numpy as jnp

    if method not in METHODS:
        raise TuneError(f"--method must be one of {', '.join(METHODS)}, got {method!r}")
    if not (isinstance(steps, int) and steps >= 1):
        raise TuneError(f"--steps must be >= 1, got {steps!r}")
    if not ranges:
        raise TuneError("give at least one --param NAME=LO..HI")
    names = [r[0] for r in ranges]
    if len(set(names)) != len(names):
        raise TuneError(f"--param: a parameter given twice in {names}")
    sc, resolved, st = prepare(
        scenario, dict(sets or {}), {"replicas": seeds, "seed": seed, "backend": "jax"}
    )
    for name in names:
        _tunable(sc, name)
        if name in (sets or {}):
            raise TuneError(f"--param {name} is also given with --set; give it once")
    lo = np.array([r[1] for r in ranges])
    hi = np.array([r[2] for r in ranges])
    for name, a, b in ranges:
        try:
            sc.params[name].check(name, a)
            sc.params[name].check(name, b)
        except ValueError as e:
            raise TuneError(f"--param {name}={a}..{b}: {e}") from None
    duration = float(duration if duration is not None else st["duration"])
    settings = {k: st[k] for k in ("seed", "replicas", "backend")}
    base = dict(resolved, **settings, duration=duration)
    sim0, run0 = sc.build(base)
    scenario_metrics = dict(run0.get("metrics") or {})
    if objective.metric not in scenario_metrics:
        raise TuneError(
            f"--objective: scenario {sc.name!r} has no metric {objective.metric!r}; its "
            f"metrics: {', '.join(scenario_metrics) or '(none)'}"
        )
    metric = _metric_for_gradient(objective.metric, scenario_metrics, sim0)
    every = max(1, round(float(run0.get("record_every") or sim0.dt) / sim0.dt))
    ticks = round(duration / sim0.dt)
    while ticks % every:
        every -= 1

    def make(theta: Any) -> Any:
        return sc.build(dict(base, **theta))[0]

    def settled(r: Rollout) -> Any:
        m = r.metrics["m"]
        k = max(1, math.ceil(SETTLED * m.shape[0]))
        return m[-k:].mean()

    def theta_of(x: np.ndarray) -> dict[str, Any]:
        return {n: float(v) for n, v in zip(names, x, strict=True)}

    key = (sc.name, repr(sorted(base.items())), tuple(names), objective.metric, duration, every)
    vg = _COMPILED.get(key)
    if vg is None:
        vg = value_and_grad(make, settled, duration, metrics={"m": metric}, every=every)
        if len(_COMPILED) >= 4:
            _COMPILED.pop(next(iter(_COMPILED)))
        _COMPILED[key] = vg
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()

    def record(step: int, x: np.ndarray, m: float, grad: np.ndarray | None) -> None:
        row = {
            "step": step,
            "params": theta_of(x),
            "metric": m,
            "loss": float(objective.loss(m)),
            "gradient": None if grad is None else dict(zip(names, grad.tolist(), strict=True)),
            "wall_s": time.perf_counter() - t0,
        }
        rows.append(row)
        if progress is not None:
            progress(step, steps, row)

    try:
        if method == "grid":
            for step, x in enumerate(_grid(lo, hi, steps), start=1):
                m, _ = vg(theta_of(x))
                record(step, x, float(m), None)
        else:
            import optax

            x0 = np.array([(start or {}).get(n, (a + b) / 2) for n, a, b in ranges], float)
            if np.any(x0 < lo) or np.any(x0 > hi):
                raise TuneError(f"--start {theta_of(x0)} lies outside the ranges")
            u = jnp.asarray((x0 - lo) / (hi - lo))
            opt = optax.adam(learning_rate)
            state = opt.init(u)
            for step in range(1, steps + 1):
                x = lo + (hi - lo) * np.asarray(u)
                m, g = vg(theta_of(x))
                m = float(m)
                dm = np.array([float(g[n]) for n in names])
                if not np.all(np.isfinite(dm)):
                    raise TuneError(
                        f"the gradient of {objective.metric} is not finite at {theta_of(x)}: "
                        "the metric has no differentiable form here (see docs/learn.md)"
                    )
                gx = objective.slope(m) * dm  # dL/dx
                record(step, x, m, gx)
                upd, state = opt.update(jnp.asarray(gx * (hi - lo)), state, u)  # (into u)
                u = jnp.clip(optax.apply_updates(u, upd), 0.0, 1.0)
    except GradientError as e:
        raise TuneError(f"scenario {sc.name!r}: {e}") from None
    best = min(rows, key=lambda r: r["loss"])
    reached = None
    if tolerance is not None and isinstance(objective.goal, float):
        reached = next(
            (r["step"] for r in rows if abs(r["metric"] - objective.goal) <= tolerance), None
        )
    config = {
        "scenario": sc.name,
        "ranges": {n: [a, b] for n, a, b in ranges},
        "objective": objective.text(),
        "method": method,
        "steps": steps,
        "seeds": seeds,
        "seed": seed,
        "duration": duration,
        "sets": dict(sets or {}),
        "learning_rate": learning_rate if method == "adam" else None,
        "tolerance": tolerance,
        "settled_fraction": SETTLED,
    }
    return TuneResult(rows=rows, best=best, reached_at=reached, config=config)


def _grid(lo: np.ndarray, hi: np.ndarray, count: int) -> list[np.ndarray]:
    """A regular grid of at most ``count`` points over the box: ``⌊count^(1/d)⌋`` cell
    centres per axis (all of them: a truncated grid would leave part of the box out)."""
    d = lo.size
    per = max(1, math.floor(count ** (1 / d) + 1e-9))
    axes = [lo[i] + (hi[i] - lo[i]) * (np.arange(per) + 0.5) / per for i in range(d)]
    return list(np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, d))


__all__ = ["METHODS", "SETTLED", "Objective", "TuneError", "TuneResult", "parse_range", "tune"]
