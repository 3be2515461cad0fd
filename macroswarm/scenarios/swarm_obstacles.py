"""``obstacle-avoidance``: the swarm crosses a field of disc obstacles (``obstacleAvoidance``).

Devices start in a column on the left and each heads to the point ``distance`` metres to its
right: ``normalize(go_to(target) + obstacle_avoidance(obstacles, min_distance, weight_norm))``,
with ``obstacles`` the simulator's vectors to the nearest edge of each disc. Three discs stand
in the way.

Metrics: ``entered`` (devices that have entered an obstacle so far: 0 with avoidance; with
``avoid=false`` some run through), ``closest`` (the closest any device has come to an
obstacle's edge so far, m: positive with avoidance), ``arrived`` (fraction within 5 m of their
target).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..core import mux, norm, normalize, rep, sense
from ..swarm.movement import go_to, obstacle_avoidance
from ._template import LATTICE, build_run, lattice, platform
from .registry import Param, Scenario, register

CENTRES = np.array([[60.0, 10.0, 0.0], [100.0, 45.0, 0.0], [140.0, 15.0, 0.0]])
"""The obstacles' centres, m (the devices start around x = 0, y = 0..50)."""


def program_of(min_distance: float, weight_norm: float, avoid: bool):
    """The aggregate program; it also keeps, per device, whether it ever entered an obstacle
    (``entered``) and the closest it came to an obstacle's edge (``closest``, m)."""
    on = 1.0 if avoid else 0.0

    def program() -> Any:
        obs = sense("obstacles")
        push = obstacle_avoidance(obs, min_distance, weight_norm, sense("obstacles_mask"))
        gap = norm(obs).map(lambda a: a.min(axis=-1))  # the simulator: ~0 inside a disc
        entered = rep(False, lambda e: e | (gap < 1e-3))
        closest = rep(np.inf, lambda c: mux(gap < c, gap, c))
        velocity = normalize(go_to(sense("target")) + push * on)
        return {"velocity": velocity, "entered": entered, "closest": closest}

    return program


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    from ..sim import Environment, Obstacles

    dep = lattice(p)
    # the target of each device: its lattice point moved `distance` m to the right
    target = np.asarray(dep.base, dtype=float) + np.array([p["distance"], 0.0, 0.0])

    def entered(frame: Any, xp: Any) -> Any:
        return (frame.outputs["entered"] & frame.alive).sum(axis=-1) * 1.0

    def closest(frame: Any, xp: Any) -> Any:
        return xp.where(frame.alive, frame.outputs["closest"], xp.inf).min(axis=-1)

    def arrived(frame: Any, xp: Any) -> Any:
        d = frame.positions - target[None]
        ok = (xp.sqrt((d * d).sum(axis=-1)) <= 5.0) & frame.alive
        return ok.sum(axis=-1) / xp.maximum(frame.alive.sum(axis=-1), 1)

    return build_run(
        p,
        program_of(p["min_distance"], p["weight_norm"], p["avoid"]),
        dep,
        metrics={"entered": entered, "closest": closest, "arrived": arrived},
        record=("entered", "closest"),
        sensors={"target": target},
        environment=Environment(obstacles=Obstacles(CENTRES, radii=p["obstacle_radius"])),
    )


params = platform(*LATTICE, rows=6, cols=2, step=10.0, jitter=2.0, radius=30.0)
params["distance"] = Param(200.0, "how far to the right each device goes, m", float, min=0.0)
params["obstacle_radius"] = Param(10.0, "radius of the discs, m", float, min=0.0)
params["min_distance"] = Param(15.0, "obstacles nearer than this push, m", float, min=0.0)
params["weight_norm"] = Param(
    5.0, "divides the push (the reference's default: 100)", float, min=1e-6
)
params["avoid"] = Param(True, "avoid obstacles (false: fly straight through)", bool)

SCENARIO = register(
    Scenario(
        name="obstacle-avoidance",
        summary="devices cross a field of discs toward their targets (obstacle_avoidance)",
        params=params,
        build=build,
        metrics={
            "entered": "devices that have entered an obstacle so far (a count)",
            "closest": "the closest any device has come to an obstacle's edge so far, m",
            "arrived": "fraction of the devices within 5 m of their target, 0..1",
        },
        columns={
            "entered": "whether the device has entered an obstacle so far (true/false)",
            "closest": "the closest the device has come to an obstacle's edge so far, m",
        },
        duration=250.0,
        tags=("movement",),
    )
)
