"""``flocking-toy``: a Vicsek flock written directly with the language.

``n`` devices start uniformly at random in a square with random headings. Each round a device
turns toward the mean heading of its neighbours (self included, ``nbr(heading).mean()``), with
a random perturbation, and flies at constant ``speed``:
``heading ← norm((1 − alpha)·heading + alpha·mean_nbr(heading) + noise·random_direction)``
(the paper's ``vicsek`` block, Sect. 4.4, with unit headings).

Metrics:

- ``order``: the Vicsek order parameter ``|mean_i heading_i|`` — about ``1/sqrt(n)`` for random
  headings, 1 for a perfectly aligned flock;
- ``spread``: root-mean-square distance of the devices from their centroid, metres (stays
  bounded while the flock holds together).
"""

from __future__ import annotations

from typing import Any

from ..core import nbr, normalize, random_direction, rep
from .registry import Param, Scenario, register


def vicsek_program(speed: float, alpha: float, noise: float):
    """The aggregate program.

    Args:
        speed: m/s. alpha: weight of the neighbours' mean heading (0..1).
        noise: weight of the random perturbation each round.
    Returns:
        A zero-argument program returning ``{"velocity", "heading"}``.
    """

    def step(h: Any) -> Any:
        mean = nbr(h).mean()
        return normalize((1.0 - alpha) * h + alpha * mean + noise * random_direction())

    def program() -> dict[str, Any]:
        heading = rep(random_direction(), step)
        return {"velocity": speed * heading, "heading": heading}

    return program


def order(frame: Any, xp: Any) -> Any:
    """``|mean heading|`` over the alive devices, per replica."""
    h = frame.outputs["heading"]
    alive = frame.alive[..., None]
    s = xp.where(alive, h, 0.0).sum(axis=1)
    return xp.sqrt((s**2).sum(axis=-1)) / xp.maximum(frame.alive.sum(axis=-1), 1)


def spread(frame: Any, xp: Any) -> Any:
    """RMS distance from the centroid of the alive devices, per replica (metres)."""
    alive = frame.alive[..., None]
    n = xp.maximum(frame.alive.sum(axis=-1), 1)[:, None]
    c = xp.where(alive, frame.positions, 0.0).sum(axis=1) / n
    d2 = ((frame.positions - c[:, None, :]) ** 2).sum(axis=-1)
    return xp.sqrt(xp.where(frame.alive, d2, 0.0).sum(axis=-1) / n[:, 0])


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    from ..sim import Simulation, deployments

    n, box = p["n"], p["box"]
    sim = Simulation(
        vicsek_program(p["speed"], p["alpha"], p["noise"]),
        deployments.uniform_box(n, (0.0, 0.0), (box, box)),
        replicas=p["replicas"],
        seed=p["seed"],
        radius=p["radius"],
        dt=1.0,
        max_speed=p["speed"],
        loss=p["loss"],
        backend=p["backend"],
    )
    run = {
        "record_every": p["record_every"],
        "record": ("heading",),
        "metrics": {"order": order, "spread": spread},
    }
    return sim, run


SCENARIO = register(
    Scenario(
        name="flocking-toy",
        summary="a Vicsek flock from nbr + mean: random headings align into one",
        params={
            "n": Param(50, "devices", int, min=1, max=5000),
            "box": Param(50.0, "side of the starting square, m", float, min=1.0),
            "radius": Param(30.0, "communication range, m", float, min=0.1),
            "speed": Param(1.0, "devices' speed, m/s", float, min=0.0),
            "alpha": Param(1.0, "weight of the neighbours' mean heading", float, min=0, max=1),
            "noise": Param(0.1, "random perturbation of the heading per round", float, min=0),
            "loss": Param(0.0, "probability that a message is lost", float, min=0.0, max=1.0),
            "record_every": Param(2.0, "seconds between recorded samples", float, min=0.01),
        },
        build=build,
        metrics={
            "order": "alignment: |mean heading| of the devices (Vicsek order parameter), 0..1",
            "spread": "RMS distance of the devices from their centroid, m",
        },
        columns={"heading": "the device's unit heading: heading_x, heading_y, heading_z"},
        duration=150.0,
    )
)
