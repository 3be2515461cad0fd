"""``brownian``: a random walk made of straight legs (Sect. 4.3).

``maintain_trajectory(lambda: brownian(scale), time)``: a random heading at ``scale`` m/s,
kept for ``time`` seconds, then a new one.

Metrics: ``displacement`` (mean distance from the starting point, m: grows like the square
root of time for a random walk), ``spread`` (m), ``speed`` (m/s: ``scale`` clamped to the top
speed).
"""

from __future__ import annotations

from typing import Any

from ..core import norm, rep, sense
from ..metrics import mean_output, speed, spread
from ..swarm.movement import brownian, maintain_trajectory
from ._swarm_common import describe
from ._template import LATTICE, build_run, lattice, platform
from .registry import Param, Scenario, register


def program_of(scale: float, time: float):
    """The aggregate program; also outputs ``travelled``, the distance from the start."""

    def program() -> dict[str, Any]:
        here = sense("position")
        start = rep(here, lambda s: s)
        v = maintain_trajectory(lambda: brownian(scale), time)
        return {"velocity": v, "travelled": norm(here - start)}

    return program


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    metrics = {"displacement": mean_output("travelled"), "spread": spread, "speed": speed}
    program = program_of(p["scale"], p["time"])
    return build_run(p, program, lattice(p), metrics=metrics, record=("travelled",))


params = platform(*LATTICE, record_every=5.0)
params["scale"] = Param(1.0, "speed of each leg, m/s", float, min=0.0)
params["time"] = Param(10.0, "duration of each straight leg, s", float, min=0.01)

SCENARIO = register(
    Scenario(
        name="brownian",
        summary="a random walk of straight legs (brownian + maintain_trajectory)",
        params=params,
        build=build,
        metrics=describe(
            "spread",
            "speed",
            displacement="mean distance of the devices from their starting point, m",
        ),
        columns={"travelled": "distance of the device from its starting point, m"},
        duration=300.0,
        tags=("movement",),
    )
)
