"""Differentiable frame metrics: the values of :mod:`macroswarm.metrics`, NaN-free gradients.

A length ``√(x·x)`` has an infinite derivative at ``x = 0``; where a metric masks that point
out with ``where`` (a device's distance to itself, a standing device's heading), reverse mode
still multiplies the zero cotangent by the infinite derivative and the gradient is NaN. These
metrics take the root of a safe argument instead (the "double where"), so each equals its
namesake of :mod:`macroswarm.metrics` (checked in tests/learn) and carries a finite gradient.

Each is a :data:`~macroswarm.metrics.FrameMetric` ``fn(frame, xp) -> (B,)``.

Smooth surrogates (for objectives whose exact form has a zero or undefined gradient):

* :func:`soft_min_distance` — a soft minimum of the pair distances (``min_distance`` is a
  hard minimum: its gradient reaches one pair only);
* :func:`soft_in_slot` — a sigmoid count of the followers within ``eps`` of their slot
  (``in_slot`` is a step function: zero gradient almost everywhere).
"""

from __future__ import annotations

from typing import Any

from ..metrics import Frame, FrameMetric, alive_mean, followers, min_distance, relative_to


def safe_length(v: Any, xp: Any) -> Any:
    """``|v|`` over the last axis, ``(..., 3) -> (...)``, with gradient 0 (not NaN) at 0."""
    s = (v * v).sum(axis=-1)
    pos = s > 0
    return xp.where(pos, xp.sqrt(xp.where(pos, s, 1.0)), 0.0)


def pair_distances(frame: Frame, xp: Any) -> Any:
    """``(B, N, N)`` distances between alive devices, m (``inf`` on the diagonal and for
    pairs with a removed device), as :func:`macroswarm.metrics.pair_distances`."""
    p = frame.positions
    n = p.shape[1]
    ok = frame.alive[:, :, None] & frame.alive[:, None, :] & ~xp.eye(n, dtype=bool)[None]
    d = safe_length(p[:, :, None, :] - p[:, None, :, :], xp)
    return xp.where(ok, d, xp.inf)


def nearest(frame: Frame, xp: Any) -> Any:
    """Mean nearest-neighbour distance of the alive devices, m (``metrics.nearest``)."""
    nn = pair_distances(frame, xp).min(axis=-1)
    return alive_mean(xp.where(xp.isfinite(nn), nn, 0.0), frame.alive, xp)


def soft_min_distance(temperature: float = 1.0) -> FrameMetric:
    """Metric: ``−τ·log Σ_{i<j} exp(−d_ij/τ)``, m — a smooth lower bound of the closest pair
    distance (within ``τ·log(pairs)`` of it), whose gradient reaches every close pair.

    Args:
        temperature: τ, m (> 0; smaller is closer to the hard minimum).
    """
    if not temperature > 0:
        raise ValueError(f"soft_min_distance: temperature must be > 0 m, got {temperature!r}")

    def fn(frame: Frame, xp: Any) -> Any:
        d = pair_distances(frame, xp)
        b = d.shape[0]
        flat = xp.where(xp.isfinite(d), d, 1e300).reshape(b, -1)
        m = flat.min(axis=-1, keepdims=True)
        # (each pair counted twice: the log(2) is taken back)
        lse = xp.log(xp.exp(-(flat - m) / temperature).sum(axis=-1) / 2.0)
        return m[:, 0] - temperature * lse

    return fn


def order(frame: Frame, xp: Any) -> Any:
    """Vicsek order parameter, 0..1: ``|Σ_i v_i/|v_i|| / N_alive`` (``metrics.order``)."""
    v = frame.velocity
    s = safe_length(v, xp)
    h = xp.where((s > 0)[..., None], v / xp.where(s > 0, s, 1.0)[..., None], 0.0)
    h = xp.where(frame.alive[..., None], h, 0.0)
    return safe_length(h.sum(axis=1), xp) / xp.maximum(frame.alive.sum(axis=-1), 1)


def slot_error(leader: int) -> FrameMetric:
    """Metric: mean distance of the alive followers from their held slot, m — the formation
    scenarios' ``slot_error`` (:func:`macroswarm.metrics.formation_metrics`); reads the
    program's ``offset`` output ``(B, N, 3)`` m.

    Args:
        leader: the leader's device id.
    """

    def fn(frame: Frame, xp: Any) -> Any:
        e = safe_length(relative_to(frame, leader) - frame.outputs["offset"], xp)
        return alive_mean(e, followers(frame, leader, xp), xp)

    return fn


def soft_in_slot(leader: int, eps: float, sharpness: float = 4.0) -> FrameMetric:
    """Metric: mean over the alive followers of ``σ(k·(eps − e_i)/eps)``, 0..1 — a smooth
    ``in_slot`` (``e_i`` the distance from the slot, m; ``k`` the sharpness).

    Args:
        leader: the leader's device id. eps: the in-slot tolerance, m (> 0).
        sharpness: ``k``, dimensionless (larger is closer to the step).
    """
    if not eps > 0:
        raise ValueError(f"soft_in_slot: eps must be > 0 m, got {eps!r}")

    def fn(frame: Frame, xp: Any) -> Any:
        e = safe_length(relative_to(frame, leader) - frame.outputs["offset"], xp)
        near = 1.0 / (1.0 + xp.exp(-sharpness * (eps - e) / eps))
        return alive_mean(near, followers(frame, leader, xp), xp)

    return fn


DIFFERENTIABLE: dict[str, FrameMetric] = {
    "nearest": nearest,
    "min_distance": min_distance,
    "order": order,
}
"""The scenario metrics (by name) whose differentiable twin takes their place in a gradient
run (the same value, a finite gradient)."""


__all__ = [
    "DIFFERENTIABLE",
    "min_distance",
    "nearest",
    "order",
    "pair_distances",
    "safe_length",
    "slot_error",
    "soft_in_slot",
    "soft_min_distance",
]
