"""The followers against one leader device: distance, velocity error, rotation around it.

Each function takes the leader's device id and returns a :data:`~.frame.FrameMetric`; the mean
is over the alive followers (every alive device but the leader). ``r_i = p_i − p_leader``.
"""

from __future__ import annotations

from typing import Any

from .frame import Frame, FrameMetric, alive_mean, length


def relative_to(frame: Frame, leader: int) -> Any:
    """``(B, N, 3)`` every device's true position relative to device ``leader``, m."""
    return frame.positions - frame.positions[:, leader : leader + 1]


def followers(frame: Frame, leader: int, xp: Any) -> Any:
    """``(B, N)`` the alive devices other than ``leader``."""
    ids = xp.arange(frame.positions.shape[1])
    return frame.alive & (ids != leader)[None, :]


def leader_distance(leader: int) -> FrameMetric:
    """Metric: mean distance of the alive followers from device ``leader``, m: ``mean_i |r_i|``."""

    def fn(frame: Frame, xp: Any) -> Any:
        d = length(relative_to(frame, leader), xp)
        return alive_mean(d, followers(frame, leader, xp), xp)

    return fn


def velocity_error(leader: int) -> FrameMetric:
    """Metric: mean velocity error of the alive followers, m/s: ``mean_i |v_i − v_leader|``."""

    def fn(frame: Frame, xp: Any) -> Any:
        v = frame.velocity
        e = length(v - v[:, leader : leader + 1], xp)
        return alive_mean(e, followers(frame, leader, xp), xp)

    return fn


def _cross_z(frame: Frame, leader: int) -> tuple[Any, Any]:
    r = relative_to(frame, leader)
    v = frame.velocity - frame.velocity[:, leader : leader + 1]
    return r, r[..., 0] * v[..., 1] - r[..., 1] * v[..., 0]


def angular_velocity(leader: int) -> FrameMetric:
    """Metric: mean angular velocity of the followers around device ``leader``, rad/s
    (positive counter-clockwise): ``mean_i (r_i × (v_i − v_leader))_z / |r_i|²``."""

    def fn(frame: Frame, xp: Any) -> Any:
        r, cz = _cross_z(frame, leader)
        r2 = (r * r).sum(axis=-1)
        w = xp.where(r2 > 0, cz / xp.where(r2 > 0, r2, 1.0), 0.0)
        return alive_mean(w, followers(frame, leader, xp), xp)

    return fn


def tangential_speed(leader: int) -> FrameMetric:
    """Metric: mean speed of the followers around device ``leader``, m/s (positive
    counter-clockwise): ``mean_i (r_i × (v_i − v_leader))_z / |r_i|``."""

    def fn(frame: Frame, xp: Any) -> Any:
        r, cz = _cross_z(frame, leader)
        rr = length(r, xp)
        w = xp.where(rr > 0, cz / xp.where(rr > 0, rr, 1.0), 0.0)
        return alive_mean(w, followers(frame, leader, xp), xp)

    return fn


__all__ = [
    "angular_velocity",
    "followers",
    "leader_distance",
    "relative_to",
    "tangential_speed",
    "velocity_error",
]
