"""What the block-library scenarios (movement, flocking, leader, planning, consensus) share.

A lattice deployment, the usual platform parameters, a builder for the
:class:`~macroswarm.sim.Simulation` and the flocking queries. The metrics live in the public
:mod:`macroswarm.metrics` (re-exported here for the scenario modules).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..metrics import (  # noqa: F401  (the scenarios' metrics, re-exported for them)
    angular_velocity,
    centroid_axis,
    distance_to,
    distinct,
    flock_metrics,
    inside_box,
    leader_distance,
    mean_output,
    min_distance,
    nearest,
    nearest_k,
    occupied_cells,
    order,
    speed,
    spread,
    tangential_speed,
    velocity_error,
)
from .registry import Param


def lattice_params(
    rows: int = 6,
    cols: int = 6,
    step: float = 10.0,
    jitter: float = 2.0,
    radius: float = 40.0,
    max_speed: float = 1.0,
    record_every: float = 1.0,
) -> dict[str, Param]:
    """Deployment and platform parameters, with scenario-specific defaults."""
    return {
        "rows": Param(rows, "lattice rows", int, min=1, max=200),
        "cols": Param(cols, "lattice columns", int, min=1, max=200),
        "step": Param(step, "lattice step, m", float, min=0.01),
        "jitter": Param(jitter, "lattice jitter, ± m", float, min=0.0),
        "radius": Param(radius, "communication range, m", float, min=0.01),
        "max_speed": Param(max_speed, "devices' top speed, m/s", float, min=0.0),
        "loss": Param(0.0, "probability that a message is lost", float, min=0.0, max=1.0),
        "noise": Param(0.0, "position perception noise sigma, m", float, min=0.0),
        "noise_model": Param(
            "pair",
            "'pair' (a draw per neighbour vector) or 'position' (the paper's: perceived positions)",
            str,
            choices=("pair", "position"),
        ),
        "record_every": Param(record_every, "seconds between recorded samples", float, min=0.01),
    }


def n_devices(p: dict[str, Any]) -> int:
    """Devices of the lattice."""
    return int(p["rows"]) * int(p["cols"])


def centre_id(p: dict[str, Any]) -> int:
    """The id of the device at (or nearest) the centre of the lattice."""
    return (int(p["rows"]) // 2) * int(p["cols"]) + int(p["cols"]) // 2


def build_simulation(
    p: dict[str, Any],
    program: Callable[[], Any],
    *,
    sensors: dict[str, Any] | None = None,
    environment: Any = None,
    deployment: Any = None,
    leader: int | None = None,
    failures: Any = None,
) -> Any:
    """The :class:`~macroswarm.sim.Simulation` of a scenario from its resolved parameters.

    ``leader``: the leader's id, given to the simulation as the per-device constant ``leader``
    (true at that device; the program need not sense it) so that pictures and the viewer mark it.
    ``failures``: a :class:`~macroswarm.sim.Failures` event (or None), passed on.
    """
    from ..sim import Simulation, deployments

    if leader is not None:
        sensors = {**(sensors or {}), "leader": np.arange(n_devices(p)) == leader}

    if deployment is None:
        end = ((int(p["cols"]) - 1) * p["step"], (int(p["rows"]) - 1) * p["step"])
        deployment = deployments.grid((0.0, 0.0), end, p["step"], p["jitter"])
    return Simulation(
        program,
        deployment,
        replicas=p["replicas"],
        seed=p["seed"],
        radius=p["radius"],
        dt=1.0,
        max_speed=p["max_speed"],
        loss=p["loss"],
        noise=p["noise"],
        noise_model=p.get("noise_model", "pair"),
        sensors=sensors,
        environment=environment,
        failures=failures,
        backend=p["backend"],
    )


# -- what the metrics mean (for `macroswarm list -v`) -------------------------------------------

METRIC_TEXT = {
    "order": "alignment: |mean heading| of the moving devices (Vicsek order parameter), 0..1; "
    "1 when all fly the same way",
    "spread": "RMS distance of the devices from their centroid, m",
    "nearest": "mean distance of a device to its nearest neighbour, m",
    "min_distance": "the closest pair of devices, m",
    "speed": "mean speed of the devices, m/s",
}
"""One line per common metric: meaning and unit."""


def describe(*names: str, **more: str) -> dict[str, str]:
    """The declaration of a scenario's metrics: common ones by name, others given."""
    return {**{n: METRIC_TEXT[n] for n in names}, **more}


FLOCK = ("order", "spread", "nearest", "min_distance")
"""The metrics of :func:`flock_metrics`."""


# -- flocking ---------------------------------------------------------------------------------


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
