"""``explore``: every device roams a box, picking a new random goal on arrival (Sect. 4.3).

``explore(min_bound, max_bound, max_velocity)``: each device holds a random goal in the box
and heads to it; within 10 m of it, it draws the next one.

Metrics: ``inside`` (fraction of devices inside the box: 1 throughout), ``occupied`` (fraction
of the 4 × 4 cells of the box holding at least one device right now: the swarm spreads over
the area), ``spread`` (RMS distance from the centroid, m), ``speed`` (m/s).
"""

from __future__ import annotations

from typing import Any

from ..metrics import inside_box, occupied_cells, speed, spread
from ..swarm.movement import explore
from ._swarm_common import describe
from ._template import LATTICE, build_run, platform
from .registry import Param, Scenario, register


def program_of(size: float, velocity: float):
    """The aggregate program: ``explore((0, 0), (size, size), velocity)``."""

    def program() -> Any:
        return explore((0.0, 0.0), (size, size), velocity)

    return program


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    from ..sim.world import deployments

    size = p["size"]
    c = size / 2.0
    half = (min(p["rows"], p["cols"]) - 1) * p["step"] / 2.0
    dep = deployments.grid(
        (c - half, c - half),
        (c - half + (p["cols"] - 1) * p["step"], c - half + (p["rows"] - 1) * p["step"]),
        p["step"],
        p["jitter"],
    )
    box = ((0.0, 0.0), (size, size))
    metrics = {
        "inside": inside_box(*box),
        "occupied": occupied_cells(*box, 4),
        "spread": spread,
        "speed": speed,
    }
    return build_run(p, program_of(size, p["max_speed"]), dep, metrics=metrics)


params = platform(*LATTICE, rows=4, cols=5, step=10.0, radius=60.0, max_speed=2.0, record_every=5.0)
params["size"] = Param(
    200.0, "side of the square to explore (corner at the origin), m", float, min=1.0
)

SCENARIO = register(
    Scenario(
        name="explore",
        summary="devices roam a square, each toward random goals inside it",
        params=params,
        build=build,
        metrics=describe(
            "spread",
            "speed",
            inside="fraction of the devices inside the box, 0..1",
            occupied="fraction of the 4 x 4 cells of the box holding a device now, 0..1",
        ),
        duration=600.0,
        tags=("movement",),
    )
)
