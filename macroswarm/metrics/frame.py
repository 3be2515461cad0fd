"""What a metric sees: the :class:`Frame` of a sample, and the :data:`FrameMetric` type.

A *frame metric* is a function ``fn(frame, xp) -> (B,)``: one number per replica, computed from
the true state of a sample (``xp`` is the array namespace, numpy or ``jax.numpy``; on JAX the
function is traced, so it must use ``xp`` and no Python control flow on values).
:meth:`macroswarm.sim.Simulation.run` evaluates every metric at every sample.

(Not to be confused with :data:`macroswarm.lib.DistanceMetric`, the neighbour distance a
gradient adds up.)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..core.types import Array


@dataclass
class Frame:
    """What a metric function sees at a sample: the true state of every device.

    Attributes:
        positions: ``(B, N, 3)`` true positions, m.
        velocity: ``(B, N, 3)`` applied velocities, m/s.
        alive: ``(B, N)`` bool, devices not removed.
        outputs: the recorded values by name, ``(B, N, ...)``.
        env: the environment's state by name (see :mod:`macroswarm.sim.world.environment`), e.g.
            ``alarms_active``.
        time: the simulated time, s (a scalar).
    """

    positions: Array
    velocity: Array
    alive: Array
    outputs: dict[str, Array]
    env: dict[str, Array]
    time: Array


FrameMetric = Callable[[Frame, Any], Any]
"""``fn(frame, xp) -> (B,)``: one value per replica at a sample."""


def alive_mean(values: Any, mask: Any, xp: Any) -> Any:
    """Mean of ``values`` ``(B, N)`` over the devices where ``mask`` ``(B, N)`` holds: ``(B,)``.

    ``Σ_i [mask_i] · v_i / max(1, Σ_i [mask_i])`` (0 for a replica with no such device).
    """
    return xp.where(mask, values, 0.0).sum(axis=-1) / xp.maximum(mask.sum(axis=-1), 1)


def length(v: Any, xp: Any) -> Any:
    """Euclidean length over the last axis: ``(..., 3) -> (...)``."""
    return xp.sqrt((v * v).sum(axis=-1))


__all__ = ["Frame", "FrameMetric", "alive_mean", "length"]
