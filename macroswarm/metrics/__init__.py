"""Metrics of a recorded frame: what tells whether a swarm behaviour happened.

A metric is a :data:`FrameMetric`, ``fn(frame, xp) -> (B,)``, evaluated by
:meth:`macroswarm.sim.Simulation.run` at every sample on the true state (:class:`Frame`);
pass them as ``Simulation.run(metrics={"order": order, ...})``. Each docstring gives the
formula and the unit. Functions with arguments (``leader_distance(24)``) return the metric.
The paper's metrics (Sect. 6.1: error(t), α, δ, ...) are in :mod:`macroswarm.metrics.paper`.

Example:
    >>> from macroswarm.metrics import order, spread, nearest_k
    >>> metrics = {"order": order, "spread": spread, "rho": nearest_k(3)}
"""

from __future__ import annotations

from .formation import formation_metrics, slot_errors
from .frame import Frame, FrameMetric, alive_mean, length
from .leader import (
    angular_velocity,
    followers,
    leader_distance,
    relative_to,
    tangential_speed,
    velocity_error,
)
from .motion import centroid_axis, order, speed, spread
from .outputs import distinct, mean_output
from .region import distance_to, inside_box, occupied_cells
from .spacing import min_distance, nearest, nearest_k, pair_distances


def flock_metrics() -> dict[str, FrameMetric]:
    """The usual metrics of a flock: ``order``, ``spread`` (m), ``nearest`` (m) and
    ``min_distance`` (m)."""
    return {"order": order, "spread": spread, "nearest": nearest, "min_distance": min_distance}


__all__ = [
    "Frame",
    "FrameMetric",
    "alive_mean",
    "angular_velocity",
    "centroid_axis",
    "distance_to",
    "distinct",
    "flock_metrics",
    "followers",
    "formation_metrics",
    "inside_box",
    "leader_distance",
    "length",
    "mean_output",
    "min_distance",
    "nearest",
    "nearest_k",
    "occupied_cells",
    "order",
    "pair_distances",
    "relative_to",
    "slot_errors",
    "speed",
    "spread",
    "tangential_speed",
    "velocity_error",
]
