"""``flocking-toy``: Vicsek's noise-driven transition, in free space, on the library block.

Where ``vicsek`` runs the paper's lattice setup (and its choice of neighbourhoods), this is the
model's own classic experiment: ``n`` devices dropped uniformly at random in a square with
random headings fly at constant ``speed``, each turning toward its neighbours' mean heading
with the library block :func:`~macroswarm.swarm.flocking.vicsek` (``heading ←
normalize(vicsek(heading, alpha, noise))``, the whole one-hop neighbourhood, itself included).
Low ``noise`` (the default, 0.1) gives one aligned flock; raise it (``--set noise=2``) and the
order melts — Vicsek et al.'s order–disorder transition.

Metrics:

- ``order``: the Vicsek order parameter ``|mean_i heading_i|`` — about ``1/sqrt(n)`` for random
  headings, 1 for a perfectly aligned flock;
- ``spread``: root-mean-square distance of the devices from their centroid, metres (stays
  bounded while the flock holds together).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from ..core import normalize, random_direction, rep
from ..metrics import spread
from ..swarm.flocking import vicsek
from ._swarm_common import describe
from ._template import build_run, platform, uniform
from .registry import Param, Scenario, register


def vicsek_program(speed: float, alpha: float, noise: float):
    """The aggregate program.

    Args:
        speed: m/s. alpha: weight of the neighbours' mean heading (0..1).
        noise: length of the random xy vector added to the heading each round.
    Returns:
        A zero-argument program returning ``{"velocity", "heading"}``.
    """

    def program() -> dict[str, Any]:
        heading = rep(random_direction(), lambda h: normalize(vicsek(h, None, alpha, noise)))
        return {"velocity": speed * heading, "heading": heading}

    return program


def heading_order(frame: Any, xp: Any) -> Any:
    """Metric: ``|mean heading|`` over the alive devices, per replica (from the recorded
    ``heading``, so a device standing still counts too)."""
    h = frame.outputs["heading"]
    alive = frame.alive[..., None]
    s = xp.where(alive, h, 0.0).sum(axis=1)
    return xp.sqrt((s**2).sum(axis=-1)) / xp.maximum(frame.alive.sum(axis=-1), 1)


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    return build_run(
        p,
        vicsek_program(p["speed"], p["alpha"], p["noise"]),
        uniform(p["n"], p["box"]),
        metrics={"order": heading_order, "spread": spread},
        record=("heading",),
        max_speed=p["speed"],
        noise=0.0,  # p["noise"] perturbs the headings: no perception noise
    )


params = platform("n", "box", "radius", n=50, box=50.0, radius=30.0)
params["n"] = replace(params["n"], max=5000)
params["radius"] = replace(params["radius"], min=0.1)
params["speed"] = Param(1.0, "devices' speed, m/s", float, min=0.0)
params["alpha"] = Param(1.0, "weight of the neighbours' mean heading", float, min=0, max=1)
params["noise"] = Param(
    0.1, "random perturbation of the heading per round (2: disorder)", float, min=0
)
params.update(platform("loss", "record_every", record_every=2.0))

SCENARIO = register(
    Scenario(
        name="flocking-toy",
        summary="Vicsek's transition in free space: low noise aligns a flock, high noise melts it",
        params=params,
        build=build,
        metrics={
            "order": "alignment: |mean heading| of the devices (Vicsek order parameter), 0..1",
            **describe("spread"),
        },
        columns={"heading": "the device's unit heading: heading_x, heading_y, heading_z"},
        duration=150.0,
    )
)
