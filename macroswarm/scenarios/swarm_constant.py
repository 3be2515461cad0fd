"""``constant-movement``: the whole swarm moves by one constant velocity (paper Sect. 4.3).

The simplest MacroSwarm program, ``Vector(2.5, 0, 0)``: a constant field, the same at every
device, read as a velocity relative to each device. The swarm translates rigidly.

Metrics: ``speed`` (mean, m/s: the constant's length), ``spread`` (RMS distance from the
centroid, m: constant for a rigid motion), ``centroid_x`` (m: grows by ``vx`` per second).
"""

from __future__ import annotations

from typing import Any

from ..core import vec
from ..metrics import centroid_axis, speed, spread
from ._swarm_common import describe
from ._template import LATTICE, build_run, lattice, platform
from .registry import Param, Scenario, register


def program_of(vx: float, vy: float):
    """The aggregate program: the constant vector ``(vx, vy, 0)``, m/s."""
    v = vec(vx, vy)

    def program() -> Any:
        return v

    return program


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    metrics = {"speed": speed, "spread": spread, "centroid_x": centroid_axis(0)}
    return build_run(p, program_of(p["vx"], p["vy"]), lattice(p), metrics=metrics)


params = platform(*LATTICE, max_speed=3.0)
params["vx"] = Param(2.5, "velocity along x, m/s", float)
params["vy"] = Param(0.0, "velocity along y, m/s", float)

SCENARIO = register(
    Scenario(
        name="constant-movement",
        summary="the swarm translates by one constant velocity (Vector(2.5, 0, 0))",
        params=params,
        build=build,
        metrics=describe(
            "speed", "spread", centroid_x="x of the devices' centroid, m (grows by vx per second)"
        ),
        duration=60.0,
        tags=("movement",),
    )
)
