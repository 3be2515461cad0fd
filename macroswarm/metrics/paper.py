"""The paper's metrics (MacroSwarm, LMCS 2025, Sect. 6.1 "Metrics"), as functions of a frame.

Each ``make_*`` returns a metric ``fn(frame, xp) -> (B,)`` for ``Simulation.run(metrics=...)``
(jnp-traceable), evaluated on the recorded frame of every sample (see
:class:`~macroswarm.sim.recording.Frame`: true positions ``(B, N, 3)``, applied velocities,
``alive`` ``(B, N)``, recorded outputs, environment state). Removed devices never count.
Functions over a whole series (:func:`time_to_formation`, :func:`time_to_heal`) take the
sampled values.

The public artifact computed some of them differently; ``artifact=True``
reproduces its quirks — nearest-4 counting the drone itself, ε fixed at 5 m, the V angle
extractor's split of the node list by id prefix — and is off by default.

Example:
    >>> from macroswarm.swarm.pattern import VShape
    >>> metrics = {"error": make_formation_error(VShape(30.0, 1.0), leader=24, eps=2.0),
    ...            "alpha": make_v_angle(leader=24)}
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..core.backend import smallest

Metric = Callable[[Any, Any], Any]

ARTIFACT_EPS = 5.0
"""The error threshold the artifact hard-codes, m."""

NORTH = (0.0, 1.0, 0.0)
"""The heading of a leader that stands still (the blocks' convention)."""


def _norm(v: Any, xp: Any) -> Any:
    return xp.sqrt((v * v).sum(axis=-1))


def _mean(values: Any, mask: Any, xp: Any) -> Any:
    return xp.where(mask, values, 0.0).sum(axis=-1) / xp.maximum(mask.sum(axis=-1), 1)


def _followers(frame: Any, leader: int, xp: Any) -> Any:
    ids = xp.arange(frame.positions.shape[1])
    return frame.alive & (ids != leader)[None, :]


def leader_heading(frame: Any, leader: int, xp: Any, default: Any = NORTH) -> Any:
    """``(B, 3)`` unit heading of the leader from its true velocity (``default`` when still)."""
    v = frame.velocity[:, leader]
    s = _norm(v, xp)[:, None]
    d = xp.asarray(np.asarray(default, float) / np.linalg.norm(default))
    return xp.where(s > 1e-12, v / xp.where(s > 1e-12, s, 1.0), d)


def desired_positions(frame: Any, shape: Any, leader: int, xp: Any, heading: Any = None) -> Any:
    """``(B, N, 3)`` p*ᵢ with perfect information, m: the leader's true position + the slot of
    follower i's rank among the **alive** followers in id order (id-based allocation), the
    slots oriented by the leader's true heading (or the fixed ``heading``)."""
    f = _followers(frame, leader, xp)
    rank = xp.cumsum(f.astype(np.int64), axis=-1) - 1
    count = f.sum(axis=-1, keepdims=True)
    h = (
        leader_heading(frame, leader, xp)
        if heading is None
        else xp.broadcast_to(xp.asarray(np.asarray(heading, float)), (frame.positions.shape[0], 3))
    )
    off = shape(xp.maximum(rank, 0), count, h[:, None, :], xp)
    return frame.positions[:, leader : leader + 1] + off


def make_formation_error(
    shape: Any,
    leader: int,
    eps: float = 2.0,
    *,
    heading: Any = None,
    artifact: bool = False,
) -> Metric:
    """error(t) = Σᵢ 𝕀(‖pᵢ(t) − p*ᵢ‖ > ε) over the alive followers: drones out of formation.

    Unit: drones (a count). p*ᵢ from :func:`desired_positions` (perfect information).

    Args:
        shape: the formation's :class:`~macroswarm.swarm.pattern.Shape` (VShape, Line, Circle).
        leader: the leader's id.
        eps: ε, m.
        heading: a fixed heading of the formation (default: the leader's true velocity).
        artifact: ε = 5 m whatever ``eps`` says (the artifact's hard-coded value).
    """
    e = ARTIFACT_EPS if artifact else float(eps)

    def error(frame: Any, xp: Any) -> Any:
        d = _norm(frame.positions - desired_positions(frame, shape, leader, xp, heading), xp)
        return ((d > e) & _followers(frame, leader, xp)).sum(axis=-1) * 1.0

    return error


def make_slot_distance(shape: Any, leader: int, *, heading: Any = None) -> Metric:
    """Mean ‖pᵢ(t) − p*ᵢ‖ over the alive followers, m (how far from formation, not a count)."""

    def dist(frame: Any, xp: Any) -> Any:
        d = _norm(frame.positions - desired_positions(frame, shape, leader, xp, heading), xp)
        return _mean(d, _followers(frame, leader, xp), xp)

    return dist


def make_v_angle(leader: int, *, heading: Any = None, artifact: bool = False) -> Metric:
    """α(t) = 1/(n−1) Σᵢ φᵢ(t): mean angle of the followers seen from the leader, degrees.

    φᵢ = |atan(Δfᵢ / Δsᵢ)|, with (Δs, Δf) the follower's offset from the leader along the
    side and the forward axis of the leader's heading: the paper's
    atan((yᵢ − y₁)/(xᵢ − x₁)) for a leader heading north, folded so that both arms count
    alike. A formed V of the blocks' angle parameter r reads r/2.

    ``artifact=True``: the artifact's extractor, aᵢ = −atan2(yᵢ − y₁, xᵢ − x₁) in degrees,
    folded as 180° − aᵢ for the ids in the second half of the node list (split by id with the
    leader counted in the first half: ids ≥ ⌈N/2⌉), whatever arm they are really on.
    """

    def alpha(frame: Any, xp: Any) -> Any:
        r = frame.positions - frame.positions[:, leader : leader + 1]
        f = _followers(frame, leader, xp)
        if artifact:
            n = frame.positions.shape[1]
            a = -xp.degrees(xp.arctan2(r[..., 1], r[..., 0]))
            second = (xp.arange(n) >= (n + 1) // 2)[None, :]
            return _mean(xp.where(second, 180.0 - a, a), f, xp)
        h = (
            leader_heading(frame, leader, xp)
            if heading is None
            else xp.broadcast_to(
                xp.asarray(np.asarray(heading, float)), (frame.positions.shape[0], 3)
            )
        )[:, None, :]
        fwd = (r * h).sum(axis=-1)
        side = r[..., 0] * h[..., 1] - r[..., 1] * h[..., 0]
        phi = xp.degrees(xp.arctan2(xp.abs(fwd), xp.abs(side)))
        return _mean(phi, f, xp)

    return alpha


def make_nearest_distance(k: int = 4, *, artifact: bool = False) -> Metric:
    """δ(t) = 1/n Σᵢ (1/k Σ_{j ∈ Nᵢ} ‖pᵢ − pⱼ‖): mean distance to the k nearest drones, m.

    Nᵢ: the k nearest alive drones other than i (fewer if fewer are alive). ``artifact=True``:
    the drone counts among its own k nearest (distance 0), as in the artifact, so the mean
    runs over 0 and the k − 1 nearest others.
    """

    def delta(frame: Any, xp: Any) -> Any:
        p = frame.positions
        n = p.shape[1]
        d = _norm(p[:, :, None, :] - p[:, None, :, :], xp)
        ok = frame.alive[:, :, None] & frame.alive[:, None, :]
        if not artifact:
            ok = ok & ~xp.eye(n, dtype=bool)[None]
        d = smallest(xp, xp.where(ok, d, xp.inf), k)
        fin = xp.isfinite(d)
        per = xp.where(fin, d, 0.0).sum(axis=-1) / xp.maximum(fin.sum(axis=-1), 1)
        return _mean(per, frame.alive, xp)

    return delta


def make_vertical_variation(leader: int) -> Metric:
    """v̄(t) = 1/(n−1) Σᵢ |yᵢ(t) − y₁(t)| over the alive followers, m (line formation)."""

    def v(frame: Any, xp: Any) -> Any:
        dy = xp.abs(frame.positions[..., 1] - frame.positions[:, leader : leader + 1, 1])
        return _mean(dy, _followers(frame, leader, xp), xp)

    return v


def make_leader_distance(leader: int) -> Metric:
    """ρ̄(t) = 1/(n−1) Σᵢ ‖pᵢ(t) − p₁(t)‖ over the alive followers, m (circle formation)."""

    def rho(frame: Any, xp: Any) -> Any:
        d = _norm(frame.positions - frame.positions[:, leader : leader + 1], xp)
        return _mean(d, _followers(frame, leader, xp), xp)

    return rho


def time_to_formation(times: Any, error: Any, tolerance: float = 0.0) -> np.ndarray:
    """The first sampled time after which error(t) stays ≤ ``tolerance``, s (NaN: never).

    Args:
        times: ``(T,)`` sample times, s.
        error: ``(T, ...)`` error(t) per sample (e.g. ``(T, B)``).
        tolerance: the allowed error (drones).
    Returns:
        ``(...)`` times, s.
    """
    t = np.asarray(times, float)
    e = np.asarray(error, float)
    bad = e > tolerance
    # the last sample that is out of tolerance; formed from the next one on
    last_bad = np.where(bad.any(axis=0), bad.shape[0] - 1 - np.argmax(bad[::-1], axis=0), -1)
    idx = last_bad + 1
    return np.where(idx < len(t), t[np.minimum(idx, len(t) - 1)], np.nan)


def make_distinct_choices(output: str = "choice") -> Metric:
    """Number of distinct values of the integer output ``output`` among the alive devices
    (consensus: 1 once everyone agrees). Unit: choices."""

    def distinct(frame: Any, xp: Any) -> Any:
        v = frame.outputs[output].astype(np.int64)
        big = np.iinfo(np.int64).max
        s = xp.sort(xp.where(frame.alive, v, big), axis=-1)
        first = xp.concatenate(
            [s[:, :1] != big, (s[:, 1:] != s[:, :-1]) & (s[:, 1:] != big)], axis=-1
        )
        return first.sum(axis=-1) * 1.0

    return distinct


def make_leader_choice_won(leader: int, output: str = "choice") -> Metric:
    """1 when every alive device holds the leader's choice, else 0 (consensus). Unitless."""

    def won(frame: Any, xp: Any) -> Any:
        v = frame.outputs[output]
        same = (v == v[:, leader : leader + 1]) | ~frame.alive
        return same.all(axis=-1) * 1.0

    return won


def make_intra_team_distance(team_output: str = "team") -> Metric:
    """Mean distance of the alive team members from their team's leader (the healer), m.

    ``team_output``: the recorded per-device output holding the id of the device's team leader
    (−1: in no team). The leaders themselves and devices in no team do not count.
    """

    def intra(frame: Any, xp: Any) -> Any:
        team = frame.outputs[team_output].astype(np.int64)
        n = frame.positions.shape[1]
        member = frame.alive & (team >= 0) & (team != xp.arange(n)[None, :])
        lead = xp.take_along_axis(frame.positions, xp.clip(team, 0, n - 1)[..., None], axis=1)
        return _mean(_norm(frame.positions - lead, xp), member, xp)

    return intra


def min_distance(frame: Any, xp: Any) -> Any:
    """min_{i≠j} ‖pᵢ − pⱼ‖ over alive pairs, m (collision check: stays > 0)."""
    p = frame.positions
    n = p.shape[1]
    d = _norm(p[:, :, None, :] - p[:, None, :, :], xp)
    ok = frame.alive[:, :, None] & frame.alive[:, None, :] & ~xp.eye(n, dtype=bool)[None]
    return xp.where(ok, d, xp.inf).min(axis=(-1, -2))


def make_nodes_in_danger(radius: float) -> Metric:
    """Alive devices within ``radius`` m of an active alarm (rescue). Unit: devices."""

    def danger(frame: Any, xp: Any) -> Any:
        a = frame.env["alarms_position"]  # (B, A, 3)
        act = frame.env["alarms_active"]  # (B, A)
        d = _norm(frame.positions[:, :, None, :] - a[:, None, :, :], xp)  # (B, N, A)
        near = ((d <= radius) & act[:, None, :]).any(axis=-1)
        return (near & frame.alive).sum(axis=-1) * 1.0

    return danger


def alarms_healed(frame: Any, xp: Any) -> Any:
    """Alarms healed so far (rescue). Unit: alarms."""
    return (frame.env["alarms_healed_at"] <= frame.time).sum(axis=-1) * 1.0


def alarms_active(frame: Any, xp: Any) -> Any:
    """Alarms spawned and not yet healed (rescue). Unit: alarms."""
    return frame.env["alarms_active"].sum(axis=-1) * 1.0


def time_to_heal(spawn_times: Any, healed_at: Any) -> np.ndarray:
    """Per alarm: healed_at − spawn time, s (NaN for an alarm never healed or never spawned).

    Args:
        spawn_times: ``(B, A)`` spawn times, s (the environment's resolved ``times``).
        healed_at: ``(B, A)`` heal times, s (``frame.env["alarms_healed_at"]``; inf: never).
    """
    s, h = np.asarray(spawn_times, float), np.asarray(healed_at, float)
    return np.where(np.isfinite(h) & np.isfinite(s), h - s, np.nan)


__all__ = [
    "ARTIFACT_EPS",
    "alarms_active",
    "alarms_healed",
    "desired_positions",
    "leader_heading",
    "make_distinct_choices",
    "make_formation_error",
    "make_intra_team_distance",
    "make_leader_choice_won",
    "make_leader_distance",
    "make_nearest_distance",
    "make_nodes_in_danger",
    "make_slot_distance",
    "make_v_angle",
    "make_vertical_variation",
    "min_distance",
    "time_to_formation",
    "time_to_heal",
]
