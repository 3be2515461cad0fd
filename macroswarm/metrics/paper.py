"""The paper's metrics (MacroSwarm, LMCS 2025, Sect. 6.1 "Metrics"), as functions of a frame.

Each ``make_*`` returns a metric ``fn(frame, xp) -> (B,)`` for ``Simulation.run(metrics=...)``
(jnp-traceable), evaluated on the recorded frame of every sample (see
:class:`~macroswarm.metrics.Frame`: true positions ``(B, N, 3)``, applied velocities,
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
from .spacing import min_distance  # the paper's min_{i≠j} ‖pᵢ − pⱼ‖ (rescue: stays > 0)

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


def desired_positions(
    frame: Any, shape: Any, leader: int, xp: Any, heading: Any = None, default: Any = NORTH
) -> Any:
    """``(B, N, 3)`` p*ᵢ with perfect information, m: the leader's true position + the slot of
    follower i's rank among the **alive** followers in id order (id-based allocation), the
    slots oriented by the leader's true heading (its velocity; ``default`` while it stands
    still) or by the fixed ``heading``."""
    f = _followers(frame, leader, xp)
    rank = xp.cumsum(f.astype(np.int64), axis=-1) - 1
    count = f.sum(axis=-1, keepdims=True)
    h = (
        leader_heading(frame, leader, xp, default)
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
    default_heading: Any = NORTH,
    artifact: bool = False,
) -> Metric:
    """error(t) = Σᵢ 𝕀(‖pᵢ(t) − p*ᵢ‖ > ε) over the alive followers: drones out of formation.

    The paper (Sect. 6.1, "Metrics"): "error(t) = Σ_{i=1}^N 𝕀(‖p_i(t) − p_i^*‖ > ε) where
    [...] p_i^* is the desired position of drone i (computed with a perfect communication)".
    Unit: drones (a count), ``(B,)``. p*ᵢ from :func:`desired_positions`: the leader's true
    position and heading, the slots re-allocated among the alive followers, never what a
    follower heard (a follower steering to a stale slot counts).

    Args:
        shape: the formation's :class:`~macroswarm.swarm.pattern.Shape` (VShape, Line, Circle).
        leader: the leader's id.
        eps: ε, m.
        heading: a fixed heading of the formation (default: the leader's true velocity).
        default_heading: the heading while the leader stands still (the blocks': north).
        artifact: ε = 5 m whatever ``eps`` says (the artifact's hard-coded value).
    """
    e = ARTIFACT_EPS if artifact else float(eps)

    def error(frame: Any, xp: Any) -> Any:
        p_star = desired_positions(frame, shape, leader, xp, heading, default_heading)
        d = _norm(frame.positions - p_star, xp)
        return ((d > e) & _followers(frame, leader, xp)).sum(axis=-1) * 1.0

    return error


def make_error_fraction(
    shape: Any,
    leader: int,
    eps: float = 2.0,
    *,
    heading: Any = None,
    default_heading: Any = NORTH,
    artifact: bool = False,
) -> Metric:
    """error(t) / (alive followers): the paper's error count as a fraction, 0..1 ``(B,)``.

    The paper's "error rate" ("with D=0.1 and P=5, the error rate reaches 20%"): the count of
    :func:`make_formation_error` (same arguments) over the number of alive followers (0 when
    there is none).
    """
    count = make_formation_error(
        shape, leader, eps, heading=heading, default_heading=default_heading, artifact=artifact
    )

    def fraction(frame: Any, xp: Any) -> Any:
        n = _followers(frame, leader, xp).sum(axis=-1)
        return count(frame, xp) / xp.maximum(n, 1)

    return fraction


def make_slot_distance(shape: Any, leader: int, *, heading: Any = None) -> Metric:
    """Mean ‖pᵢ(t) − p*ᵢ‖ over the alive followers, m (how far from formation, not a count)."""

    def dist(frame: Any, xp: Any) -> Any:
        d = _norm(frame.positions - desired_positions(frame, shape, leader, xp, heading), xp)
        return _mean(d, _followers(frame, leader, xp), xp)

    return dist


def make_v_angle(leader: int, *, heading: Any = None, artifact: bool = False) -> Metric:
    """α(t) = 1/(n−1) Σᵢ φᵢ(t): mean angle of the followers seen from the leader, degrees.

    The paper (Sect. 6.1): "φ_t = arctan((y_i(t) − y_1(t)) / (x_i(t) − x_1(t))) [...]
    α(t) = 1/(n−1) Σ_{i=2}^n φ_t", d_1 the leader. Read literally, the two arms of a V behind
    a leader heading north give +r/2 and −r/2 and α averages to about 0; the artifact folds
    one arm (below), this function folds both with |·|. ``(B,)``, degrees.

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

    The paper (Sect. 6.1, separation): "we find the four nearest drones excluding itself,
    denoted by N_i(t) [...] δ̄^N_i(t) = 1/4 Σ_{d_j ∈ N_i(t)} ρ(p_i(t), p_j(t)) [...]
    δ̄(t) = 1/n Σ_{i=1}^n δ̄^N_i(t)" (k = 4; the mean runs over every alive drone, the leader
    included). ``(B,)``, m.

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
    """v̄(t) = 1/(n−1) Σᵢ |yᵢ(t) − y₁(t)| over the alive followers, m (line formation).

    The paper (Sect. 6.1): "the average of the vertical distance between the lead drone and
    the other drones [...] v̄(t) = 1/(n−1) Σ_{i=2}^n |y_i(t) − y_1(t)|" (0 once the line along
    x is formed). ``(B,)``, m.
    """

    def v(frame: Any, xp: Any) -> Any:
        dy = xp.abs(frame.positions[..., 1] - frame.positions[:, leader : leader + 1, 1])
        return _mean(dy, _followers(frame, leader, xp), xp)

    return v


def make_leader_distance(leader: int) -> Metric:
    """ρ̄(t) = 1/(n−1) Σᵢ ‖pᵢ(t) − p₁(t)‖ over the alive followers, m (circle formation).

    The paper (Sect. 6.1): "we compute the distance between the lead drone and the drone d_i
    [...] ρ̄(t) = 1/(n−1) Σ_{i=2}^n ρ(p_1(t), p_i(t))" (the radius once formed). ``(B,)``, m.
    """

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


def make_on_leader(leader: int, output: str = "choice") -> Metric:
    """Fraction of the alive devices holding the leader's choice, 0..1 ``(B,)`` (consensus).

    The paper (Sect. 6.1, "Consensus"): "the system always converges to a single choice (the
    one of the leader)"; "with D=0.4 the drones do not converge to the leader's preference".
    The leader's choice is its current ``output`` (the leader itself counts, so a lone leader
    reads 1); 1 when every alive device agrees with it.
    """

    def on_leader(frame: Any, xp: Any) -> Any:
        v = frame.outputs[output]
        same = (v == v[:, leader : leader + 1]) & frame.alive
        return same.sum(axis=-1) / xp.maximum(frame.alive.sum(axis=-1), 1)

    return on_leader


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


def make_team_fewest(healers: bool, team_output: str = "team", healer_output: str = "healer"):
    """The fewest healers (``healers``) or explorers in one team, over the teams, ``(B,)``.

    The paper (Sect. 6.2, "Setup"): "The node should form teams of at least one healer and
    several explorers". A team is the alive devices that record the same team id
    (``team_output``, the id of the team's leader; −1: in no team); a healer is a device whose
    ``healer_output`` is true. Over the teams present, the smallest number of healers (or of
    explorers) a team counts, the leader included; NaN while no team has formed. Unit: devices.
    """

    def fewest(frame: Any, xp: Any) -> Any:
        team = frame.outputs[team_output].astype(np.int64)
        healer = frame.outputs[healer_output].astype(bool)
        n = frame.positions.shape[1]
        member = frame.alive & (team >= 0)
        kind = member & (healer if healers else ~healer)
        ids = xp.arange(n)[None, None, :]
        in_team = (team[..., None] == ids) & member[..., None]  # (B, N devices, N team ids)
        count = (in_team & kind[..., None]).sum(axis=1)  # (B, N): per team id
        present = in_team.any(axis=1)
        low = xp.where(present, count, n + 1).min(axis=-1) * 1.0
        return xp.where(present.any(axis=-1), low, np.nan)

    return fewest


def make_nodes_in_danger(radius: float) -> Metric:
    """Alive devices within ``radius`` m of an active alarm (rescue). Unit: devices."""

    def danger(frame: Any, xp: Any) -> Any:
        a = frame.env["alarms_position"]  # (B, A, 3)
        act = frame.env["alarms_active"]  # (B, A)
        d = _norm(frame.positions[:, :, None, :] - a[:, None, :, :], xp)  # (B, N, A)
        near = ((d <= radius) & act[:, None, :]).any(axis=-1)
        return (near & frame.alive).sum(axis=-1) * 1.0

    return danger


def danger_nodes(frame: Any, xp: Any) -> Any:
    """The paper's "number of nodes in danger" (Sect. 6.2): the active alarms, ``(B,)``.

    "we expect the nodes in danger to increase up to S_k minutes and then decrease tending
    towards zero [...] since danger nodes stop to be spawn after S_k minutes and therefore the
    healer nodes can heal all the remaining nodes": a danger node is an alarm spawned and not
    yet healed, whether or not a drone has found it. Unit: alarms (a count).
    """
    return frame.env["alarms_active"].sum(axis=-1) * 1.0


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
    "danger_nodes",
    "desired_positions",
    "leader_heading",
    "make_distinct_choices",
    "make_error_fraction",
    "make_formation_error",
    "make_intra_team_distance",
    "make_leader_choice_won",
    "make_leader_distance",
    "make_nearest_distance",
    "make_nodes_in_danger",
    "make_on_leader",
    "make_slot_distance",
    "make_team_fewest",
    "make_v_angle",
    "make_vertical_variation",
    "min_distance",
    "time_to_formation",
    "time_to_heal",
]
