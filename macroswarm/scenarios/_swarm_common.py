"""What the block-library scenarios (movement, flocking, leader, planning, consensus) share
besides the template (:mod:`._template`): what their common metrics mean, and the flocking
neighbourhood queries."""

from __future__ import annotations

from typing import Any

from .registry import Param

METRIC_TEXT = {
    "order": "alignment: |mean heading| of the moving devices (Vicsek order parameter), 0..1; "
    "1 when all fly the same way",
    "spread": "RMS distance of the devices from their centroid, m",
    "nearest": "mean distance of a device to its nearest neighbour, m",
    "min_distance": "the closest pair of devices, m",
    "speed": "mean speed of the devices, m/s",
}
"""One line per common metric of :mod:`macroswarm.metrics`: meaning and unit (for
``macroswarm list -v``)."""


def describe(*names: str, **more: str) -> dict[str, str]:
    """The declaration of a scenario's metrics: common ones by name, others given."""
    return {**{n: METRIC_TEXT[n] for n in names}, **more}


FLOCK = ("order", "spread", "nearest", "min_distance")
"""The metrics of :func:`macroswarm.metrics.flock_metrics`."""


def query_params(default: str = "one-hop", size: float = 30.0) -> dict[str, Param]:
    """The neighbourhood query of a flocking scenario: its kind and its range / count."""
    return {
        "query": Param(
            default,
            "neighbourhood: 'one-hop', 'range' (within query_size m) or 'nearest' (query_size "
            "nearest, self included)",
            str,
            choices=("one-hop", "range", "nearest"),
        ),
        "query_size": Param(size, "range (m) or number of nearest of the query", float, min=1.0),
    }


def make_query(kind: str, size: float) -> Any:
    """The :mod:`~macroswarm.swarm.neighbourhood` query named by ``kind``."""
    from ..swarm.neighbourhood import (
        OneHopNeighbourhood,
        OneHopNeighbourhoodNearestN,
        OneHopNeighbourhoodWithinRange,
    )

    if kind == "range":
        return OneHopNeighbourhoodWithinRange(float(size))
    if kind == "nearest":
        return OneHopNeighbourhoodNearestN(int(size))
    return OneHopNeighbourhood()
