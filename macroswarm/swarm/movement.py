"""Movement blocks (MacroSwarm ``BaseMovementLib`` and ``GPSMovement``).

Every block returns a *velocity field*: a vector field ``(B, N, 3)`` in m/s (the platform
clamps it to the devices' maximum speed). Positions come from ``sense("position")`` (metres,
absolute coordinates as a GPS gives them). Blocks compose by adding their fields::

    v = normalize(maintain_trajectory(lambda: brownian(), 10.0)
                  + obstacle_avoidance(sense("obstacles"), 30.0))

Paper / ScaFi name → Python: ``standStill`` → :func:`stand_still`, ``brownian`` →
:func:`brownian`, ``goTo`` → :func:`go_to`, ``explore`` → :func:`explore`, ``isClose`` →
:func:`is_close`, ``maintainTrajectory`` → :func:`maintain_trajectory`, ``maintainUntil`` →
:func:`maintain_until`, ``obstacleAvoidance`` → :func:`obstacle_avoidance`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..core import (
    Field,
    apply,
    as_field,
    mux,
    norm,
    normalize,
    random_direction,
    random_uniform,
    rep,
    sense,
)
from ..core.vector import ZERO
from ..lib import impulses_every

Point = Field | np.ndarray | Sequence[float]
"""A point or vector: a field ``(B, N, 3)``, or a constant of 2 or 3 coordinates (metres)."""


def as_point(p: Any) -> Any:
    """A constant 2- or 3-coordinate point as a float 3-vector (z = 0); fields pass through.

    Args:
        p: a :class:`~macroswarm.core.Field` of vectors ``(B, N, 3)``, or a sequence/array of
            2 or 3 numbers (metres).
    Returns:
        The field unchanged, or a numpy array of shape ``(3,)``.
    """
    if isinstance(p, Field):
        return p
    a = np.asarray(p, dtype=float)
    if a.shape == (2,):
        return np.array([a[0], a[1], 0.0])
    if a.shape != (3,):
        raise ValueError(
            f"a point needs 2 or 3 coordinates (x, y[, z]) in metres, got shape {a.shape}; "
            "for a different point per device pass a vector field (B, N, 3)"
        )
    return a


def _zero_field() -> Field:
    """The zero vector at every device, ``(B, N, 3)``."""
    return as_field(ZERO)


def stand_still() -> Field:
    """Stay where you are (MacroSwarm ``standStill``).

    Returns:
        The zero velocity field ``(B, N, 3)``, m/s.

    Example:
        >>> v = stand_still()   # every device holds its position
    """
    return _zero_field()


def brownian(scale: Any = 1.0) -> Field:
    """A random walk step (MacroSwarm ``brownian``).

    A fresh uniformly random direction in the xy-plane each round, times ``scale``.

    Args:
        scale: speed of the step in m/s (a number or a number field).
    Returns:
        Velocity field ``(B, N, 3)`` of length ``scale`` m/s, new every round.

    Example:
        >>> v = brownian(2.0)                         # jitter around at 2 m/s
        >>> v = maintain_trajectory(brownian, 10.0)   # a new random heading every 10 s
    """
    return random_direction(2) * scale


def go_to(destination: Point, max_velocity: Any = 1.0) -> Field:
    """Head to a point (MacroSwarm ``goTo``).

    ``normalize(destination − position) · max_velocity``; zero once exactly there.

    Args:
        destination: the target point in metres (2 or 3 coordinates, or a vector field giving
            each device its own target).
        max_velocity: speed in m/s.
    Returns:
        Velocity field ``(B, N, 3)``, m/s, of length ``max_velocity``.

    Example:
        >>> v = go_to((100.0, 50.0))           # the whole swarm converges on (100, 50)
        >>> v = go_to((100.0, 50.0), 5.5)      # at 20 km/h
    """
    here = sense("position")
    return normalize(as_point(destination) - here) * max_velocity


def is_close(goal: Point, distance: Any = 10.0) -> Field:
    """Whether the device is near a point (MacroSwarm ``isClose``).

    Args:
        goal: the point in metres (constant or vector field).
        distance: how near counts as close, metres (inclusive).
    Returns:
        Boolean field ``(B, N)``: ``|position − goal| ≤ distance``.

    Example:
        >>> arrived = is_close((100.0, 50.0), distance=5.0)
        >>> v = maintain_until(go_to((100.0, 50.0)), arrived)
    """
    return norm(sense("position") - as_point(goal)) <= distance


def _random_point(min_bound: Any, max_bound: Any) -> Field:
    lo, hi = as_point(min_bound), as_point(max_bound)
    return lo + random_uniform(shape=(3,)) * (hi - lo)


def explore(
    min_bound: Point, max_bound: Point, max_velocity: Any = 1.0, *, reach: float = 10.0
) -> Field:
    """Wander a rectangular area (MacroSwarm ``explore``).

    Each device keeps a random goal inside the box (``rep``); when it gets within ``reach``
    of it (:func:`is_close`) it draws a new one. Returns :func:`go_to` of the goal.

    Args:
        min_bound, max_bound: opposite corners of the box, metres (2 or 3 coordinates; with 2,
            z = 0).
        max_velocity: speed in m/s.
        reach: distance at which a goal counts as reached, metres (the reference's 10 m).
    Returns:
        Velocity field ``(B, N, 3)``, m/s.

    Example:
        >>> v = explore((0, 0), (500, 500))                      # roam a 500 m square
        >>> v = normalize(explore((0, 0), (500, 500)) + obstacle_avoidance(obs, 30.0))
    """
    fresh = _random_point(min_bound, max_bound)
    first = _random_point(min_bound, max_bound)
    goal = rep(first, lambda g: mux(is_close(g, reach), fresh, g))
    return go_to(goal, max_velocity)


def maintain_trajectory(gen: Callable[[], Any] | Any, time: float) -> Any:
    """Keep a velocity for a while, then take a new one (MacroSwarm ``maintainTrajectory``).

    ``rep(gen)``: the previous velocity is kept and replaced by a fresh ``gen`` every
    ``time`` seconds of the device's own clock (and in the first round).

    Args:
        gen: a zero-argument function returning a velocity field (e.g. :func:`brownian`) —
            called every round, as constructs must be — or a velocity field.
        time: how long each velocity is kept, seconds (> 0).
    Returns:
        Velocity field ``(B, N, 3)``, m/s.

    Example:
        >>> v = maintain_trajectory(brownian, 5.0)   # a new random heading every 5 s
        >>> v = maintain_trajectory(lambda: brownian(3.0), 20.0)
    """
    fresh = gen() if callable(gen) else gen
    renew = impulses_every(time)
    return rep(fresh, lambda prev: mux(renew, fresh, prev))


def maintain_until(velocity: Any, condition: Any) -> Any:
    """Move until a condition holds, then stop (MacroSwarm ``maintainUntil``).

    Args:
        velocity: velocity field ``(B, N, 3)``, m/s.
        condition: boolean field ``(B, N)``.
    Returns:
        Zero where ``condition`` holds, ``velocity`` elsewhere, ``(B, N, 3)`` m/s.

    Example:
        >>> goal = (100.0, 0.0)
        >>> v = maintain_until(go_to(goal), is_close(goal))
    """
    return mux(condition, ZERO, velocity)


def obstacle_avoidance(
    obstacles: Any, min_distance: Any, weight_norm: Any = 100.0, mask: Any = None
) -> Field:
    """A push away from near obstacles (MacroSwarm ``obstacleAvoidance``).

    For each obstacle vector ``o`` (from the device to the obstacle) closer than
    ``min_distance``, add ``normalize(o) · (min_distance − |o|) / weight_norm``; return the
    negated sum. Far obstacles, masked-out slots and zero vectors contribute nothing.

    Args:
        obstacles: vector field ``(B, N, M, 3)`` (value shape ``(M, 3)``), metres — e.g.
            ``sense("obstacles")`` in a :class:`~macroswarm.sim.Simulation` — or ``(B, N, 3)``
            for one obstacle.
        min_distance: range of the push, metres.
        weight_norm: divides the push: each obstacle adds at most ``min_distance/weight_norm``
            m/s (the reference's default 100 gives a gentle push; lower it for a firmer one).
        mask: optional boolean field ``(B, N, M)`` of the real obstacle slots (e.g.
            ``sense("obstacles_mask")``).
    Returns:
        Velocity field ``(B, N, 3)``, m/s, pointing away from the near obstacles.

    Example:
        >>> push = obstacle_avoidance(sense("obstacles"), 30.0, 10.0, sense("obstacles_mask"))
        >>> v = normalize(go_to((500, 0)) + push)
    """
    o = obstacles if isinstance(obstacles, Field) else Field(np.asarray(obstacles, dtype=float))
    if o.value_shape == (3,):
        o = o.map(lambda a: a[:, :, None, :])
    xp = o.xp
    d = norm(o)  # value shape (M,)
    near = (d < min_distance) & (d > 0.0)
    if mask is not None:
        near = near & mask
    w = apply(lambda nr, dd: xp.where(nr, (min_distance - dd) / weight_norm, 0.0), near, d)
    push = normalize(o) * w.map(lambda a: a[..., None])
    return -push.map(lambda a: xp.sum(a, axis=2))


__all__ = [
    "Point",
    "as_point",
    "brownian",
    "explore",
    "go_to",
    "is_close",
    "maintain_trajectory",
    "maintain_until",
    "obstacle_avoidance",
    "stand_still",
]
