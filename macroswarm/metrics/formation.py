"""Metrics of a formation around a leader: how far each follower is from its slot.

The program records each device's slot as the output ``offset`` ``(B, N, 3)`` (its target
position relative to the leader, m) and whether it is cut off from the leader as ``lost``
``(B, N)``; the paper's error metric compares the true position with ``p* = p_leader + offset``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .frame import Frame, FrameMetric, alive_mean, length
from .leader import followers, relative_to


def slot_errors(frame: Frame, xp: Any, leader: int) -> Any:
    """``(B, N)`` each device's distance from its slot, m: ``|p_i − (p_leader + offset_i)|``."""
    return length(relative_to(frame, leader) - frame.outputs["offset"], xp)


def formation_metrics(
    leader: int, eps: float, shape_metric: tuple[str, Callable[[Any, Any], Any]] | None = None
) -> dict[str, FrameMetric]:
    """The metrics of a formation around device ``leader``.

    * ``in_slot``: fraction (0..1) of the alive followers within ``eps`` m of their slot;
    * ``slot_error``: mean distance of the alive followers from their slot, m;
    * ``lost``: number of alive devices cut off from the leader (the recorded ``lost``);
    * with ``shape_metric = (name, fn)``: ``name``, the mean over the alive followers of
      ``fn(frame, xp)`` ``(B, N)`` (a per-device shape measure, in its own unit).

    Args:
        leader: the leader's device id.
        eps: the in-slot tolerance, m.
        shape_metric: an optional per-device shape measure and its name.
    """

    def in_slot(frame: Frame, xp: Any) -> Any:
        near = (slot_errors(frame, xp, leader) <= eps) * 1.0
        return alive_mean(near, followers(frame, leader, xp), xp)

    def slot_error(frame: Frame, xp: Any) -> Any:
        return alive_mean(slot_errors(frame, xp, leader), followers(frame, leader, xp), xp)

    def lost(frame: Frame, xp: Any) -> Any:
        return (frame.outputs["lost"] & frame.alive).sum(axis=-1) * 1.0

    out: dict[str, FrameMetric] = {"in_slot": in_slot, "slot_error": slot_error, "lost": lost}
    if shape_metric is not None:
        name, fn = shape_metric

        def shape(frame: Frame, xp: Any) -> Any:
            return alive_mean(fn(frame, xp), followers(frame, leader, xp), xp)

        out[name] = shape
    return out


__all__ = ["formation_metrics", "slot_errors"]
