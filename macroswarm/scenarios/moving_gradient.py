"""``moving-gradient``: a gradient computed by a swarm that keeps moving.

``n`` devices start uniformly at random in a square and wander in it (a correlated random walk:
each round a device keeps its heading, perturbed by a random direction, at ``speed``; at a wall of
the square it bounces: the component of its heading that points out is reversed). They stay in
the square and keep filling it evenly, corners included. Device 0 is the source of a
:func:`~macroswarm.lib.gradient` (ScaFi ``fastGradient``); as the devices move, the topology
changes under it and the gradient keeps re-stabilising.

Metrics (from the true positions, each sample):

- ``reached``: fraction of devices with a finite gradient;
- ``error``: mean absolute difference, in metres, between the gradient and the true shortest-path
  distance from the source on the unit-disk graph of that instant (devices the source can
  reach), computed by Bellman–Ford inside the metric;
- ``rel_error``: ``error`` divided by the mean true distance;
- ``in_square``: fraction of the devices inside the square (1 up to a step's overshoot: a
  device that leaves it turns back the next round);
- ``corners``: fraction of the devices in the square's corners, outside its inscribed disc
  (``1 − π/4 ≈ 0.21`` for devices spread uniformly over the square, 0 for a disc).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from ..core import apply, mid, normalize, random_direction, sense
from ..lib import gradient
from ._template import build_run, platform, uniform
from .registry import Param, Scenario, register


def wander_program(speed: float, box: float, turn: float):
    """The aggregate program.

    Args:
        speed: m/s. box: side of the square the devices stay in (corner at the origin), m.
        turn: weight of the random perturbation of the heading each round (0 = straight lines).
    Returns:
        A zero-argument program returning ``{"velocity", "gradient"}``.
    """
    centre = np.array([box / 2, box / 2, 0.0])

    def program() -> dict[str, Any]:
        d = gradient(mid() == 0)
        pos = sense("position")
        heading = normalize(normalize(sense("velocity")) + turn * random_direction())
        # at a wall, the component of the heading that points further out is reversed (a
        # bounce), so the walk fills the square evenly, corners included
        out = (pos - centre).map(lambda a: abs(a) > box / 2)
        away = apply(lambda o, h, r: o & (h * r > 0), out, heading, pos - centre)
        bounced = apply(lambda a, h: h * (1.0 - 2.0 * a), away, heading)
        return {"velocity": speed * bounced, "gradient": d}

    return program


def shortest_paths(positions: Any, alive: Any, radius: float, iterations: int, xp: Any) -> Any:
    """Distances from device 0 on the unit-disk graph, ``(B, N)`` (+inf where unreachable).

    Bellman–Ford with ``iterations`` relaxations over dense ``(B, N, N)`` weights: exact when
    the shortest paths have at most ``iterations`` hops.
    """
    delta = positions[:, :, None, :] - positions[:, None, :, :]
    w = xp.sqrt((delta**2).sum(axis=-1))
    link = (w <= radius) & alive[:, :, None] & alive[:, None, :]
    w = xp.where(link, w, xp.inf)
    n = positions.shape[1]
    d = xp.where((xp.arange(n) == 0) & alive, 0.0, xp.inf)
    for _ in range(iterations):
        d = xp.minimum(d, (d[:, None, :] + w).min(axis=-1))
    return d


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    n, box, radius = p["n"], p["box"], p["radius"]
    # enough relaxations for any shortest path that crosses the square a few times
    iterations = int(min(n - 1, math.ceil(4 * math.sqrt(2) * box / radius) + 10))

    def _truth(frame: Any, xp: Any) -> tuple[Any, Any, Any]:
        true = shortest_paths(frame.positions, frame.alive, radius, iterations, xp)
        g = frame.outputs["gradient"]
        ok = xp.isfinite(true) & xp.isfinite(g) & frame.alive
        return true, g, ok

    def reached(frame: Any, xp: Any) -> Any:
        g = frame.outputs["gradient"]
        alive = frame.alive
        return (xp.isfinite(g) & alive).sum(axis=-1) / xp.maximum(alive.sum(axis=-1), 1)

    def error(frame: Any, xp: Any) -> Any:
        true, g, ok = _truth(frame, xp)
        diff = xp.where(ok, xp.abs(g - xp.where(ok, true, 0.0)), 0.0)
        return diff.sum(axis=-1) / xp.maximum(ok.sum(axis=-1), 1)

    def rel_error(frame: Any, xp: Any) -> Any:
        true, g, ok = _truth(frame, xp)
        diff = xp.where(ok, xp.abs(g - xp.where(ok, true, 0.0)), 0.0).sum(axis=-1)
        return diff / xp.maximum(xp.where(ok, true, 0.0).sum(axis=-1), 1e-9)

    centre = np.array([box / 2, box / 2])

    def in_square(frame: Any, xp: Any) -> Any:
        d = xp.abs(frame.positions[..., :2] - xp.asarray(centre))
        inside = (d <= box / 2 + p["speed"]).all(axis=-1) & frame.alive
        return inside.sum(axis=-1) / xp.maximum(frame.alive.sum(axis=-1), 1)

    def corners(frame: Any, xp: Any) -> Any:
        d = frame.positions[..., :2] - xp.asarray(centre)
        out = ((d * d).sum(axis=-1) > (box / 2) ** 2) & frame.alive
        return out.sum(axis=-1) / xp.maximum(frame.alive.sum(axis=-1), 1)

    metrics = {
        "reached": reached,
        "error": error,
        "rel_error": rel_error,
        "in_square": in_square,
        "corners": corners,
    }
    program = wander_program(p["speed"], box, p["turn"])
    return build_run(
        p, program, uniform(n, box), metrics=metrics, record=("gradient",), max_speed=p["speed"]
    )


params = platform("n", "box", "radius", n=100, box=400.0, radius=80.0)
params["n"] = replace(params["n"], min=2, max=2000)
params["box"] = replace(params["box"], help="side of the square the devices wander in, m")
params["radius"] = replace(params["radius"], min=0.1)
params["speed"] = Param(1.0, "devices' speed, m/s", float, min=0.0)
params["turn"] = Param(0.3, "random perturbation of the heading per round", float, min=0.0)
params.update(platform("loss", "noise", "record_every", record_every=5.0))


SCENARIO = register(
    Scenario(
        name="moving-gradient",
        summary="a gradient from device 0 over a swarm doing a random walk in a square",
        params=params,
        build=build,
        metrics={
            "reached": "fraction of the devices with a finite gradient, 0..1",
            "error": "mean |gradient - true shortest-path distance| over the reached devices, m",
            "rel_error": "error divided by the mean true distance (dimensionless)",
            "in_square": "fraction of the devices inside the square, 0..1",
            "corners": "fraction of the devices in the square's corners, outside its inscribed "
            "disc, 0..1 (about 0.21 when the square is evenly filled)",
        },
        columns={"gradient": "estimated distance from device 0, m (inf while unreached)"},
        duration=200.0,
        pair_metrics=True,  # the true distances: Bellman-Ford over (B, N, N) weights
    )
)
