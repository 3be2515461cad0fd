"""Metrics of a recorded program output (``frame.outputs[name]``, ``(B, N)``)."""

from __future__ import annotations

from typing import Any

from .frame import Frame, FrameMetric, alive_mean


def distinct(name: str, n_values: int) -> FrameMetric:
    """Metric: how many distinct values of ``0..n_values-1`` the alive devices hold in the
    recorded integer output ``name`` (a count, 0..n_values).

    Args:
        name: a recorded output (``Simulation.run(record=(name, ...))``).
        n_values: the values range over ``0..n_values-1``.
    """

    def fn(frame: Frame, xp: Any) -> Any:
        v = frame.outputs[name]
        hit = (v[..., None] == xp.arange(n_values)) & frame.alive[..., None]
        return hit.any(axis=1).sum(axis=-1) * 1.0

    return fn


def mean_output(name: str) -> FrameMetric:
    """Metric: ``mean_i out_i`` over the alive devices of the recorded number output ``name``
    (in the output's unit; a boolean output gives the fraction that is true)."""

    def fn(frame: Frame, xp: Any) -> Any:
        return alive_mean(frame.outputs[name] * 1.0, frame.alive, xp)

    return fn


__all__ = ["distinct", "mean_output"]
