"""``reynolds``: boids — separation, alignment and cohesion (MacroSwarm ``reynold``, Sect. 4.4).

``rep(brownian(), v -> normalize(reynolds(v, vision, separation_query, w_sep, w_align, w_coh)))``
with the vision ``OneHopNeighbourhoodWithinRange(vision)`` and the separation query
``OneHopNeighbourhoodWithinRange(separation)``.

Every rule contributes a unit vector, so the weights say which rule wins. The defaults (alignment
2, separation 1, cohesion 0.1) make a flock: the random headings align while no two boids come
much closer than the separation range (what was measured: docs/scenarios-notes.md).

Metrics: ``order`` (``|mean heading|``: above 0.9 once flocking), ``min_distance`` (the closest
pair, m: stays near the separation range), ``nearest`` (m: settles about the separation range),
``spread`` (m: bounded, cohesion holds the flock together).
"""

from __future__ import annotations

from typing import Any

from ..core import normalize, rep
from ..metrics import flock_metrics
from ..swarm.flocking import OneHopNeighbourhoodWithinRange, reynolds
from ..swarm.movement import brownian
from ._swarm_common import FLOCK, describe
from ._template import LATTICE, build_run, lattice, platform
from .registry import Param, Scenario, register


def program_of(p: dict[str, Any]):
    """The aggregate program."""
    vision = OneHopNeighbourhoodWithinRange(p["vision"])
    near = OneHopNeighbourhoodWithinRange(p["separation"])
    w = (p["separation_weight"], p["alignment_weight"], p["cohesion_weight"])
    weighting = p["weighting"]

    def program() -> Any:
        def step(v: Any) -> Any:
            return normalize(reynolds(v, vision, near, *w, separation_weighting=weighting))

        return rep(brownian(), step) * p["max_speed"]

    return program


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    return build_run(p, program_of(p), lattice(p), metrics=flock_metrics())


params = platform(*LATTICE, step=15.0, radius=60.0)
params["vision"] = Param(40.0, "range of alignment and cohesion, m", float, min=0.0)
params["separation"] = Param(10.0, "range of separation, m", float, min=0.0)
params["separation_weight"] = Param(1.0, "weight of separation", float)
params["alignment_weight"] = Param(2.0, "weight of alignment", float)
params["cohesion_weight"] = Param(0.1, "weight of cohesion", float)
params["weighting"] = Param(
    "reference",
    "separation weighting: 'reference' or 'inverse_distance'",
    str,
    choices=("reference", "inverse_distance"),
)

SCENARIO = register(
    Scenario(
        name="reynolds",
        summary="boids flock: separation, alignment and cohesion (reynolds)",
        params=params,
        build=build,
        metrics=describe(*FLOCK),
        duration=150.0,
        tags=("flocking",),
        pair_metrics=True,  # nearest, min_distance
    )
)
