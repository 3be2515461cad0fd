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

from typing import Any

from ..core import normalize, random_direction, rep
from ..swarm.flocking import vicsek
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
        summary="Vicsek's transition in free space: low noise aligns a flock, high noise melts it",
        params={
            "n": Param(50, "devices", int, min=1, max=5000),
            "box": Param(50.0, "side of the starting square, m", float, min=1.0),
            "radius": Param(30.0, "communication range, m", float, min=0.1),
            "speed": Param(1.0, "devices' speed, m/s", float, min=0.0),
            "alpha": Param(1.0, "weight of the neighbours' mean heading", float, min=0, max=1),
            "noise": Param(
                0.1, "random perturbation of the heading per round (2: disorder)", float, min=0
            ),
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
