"""``vicsek``: random headings align into one flock (MacroSwarm ``vicsek``, Sect. 4.4).

``rep(brownian(), v -> normalize(vicsek(v, query, alpha, epsilon)) · speed)``: each round a
device turns its heading toward the mean heading of the neighbours the query sees (itself
included) by ``alpha``, plus noise of length ``epsilon``, and flies at constant speed.

Metrics: ``order`` (the order parameter ``|mean heading|``: about 1/√N at the start, above 0.9
once the flock has formed), ``spread``, ``nearest`` and ``min_distance`` (m).
"""

from __future__ import annotations

from typing import Any

from ..core import normalize, rep
from ..metrics import flock_metrics
from ..swarm.flocking import vicsek
from ..swarm.movement import brownian
from ._swarm_common import FLOCK, describe, make_query, query_params
from ._template import LATTICE, build_run, lattice, platform
from .registry import Param, Scenario, register


def program_of(query: Any, alpha: float, epsilon: float, speed: float):
    """The aggregate program."""

    def program() -> Any:
        heading = rep(brownian(), lambda v: normalize(vicsek(v, query, alpha, epsilon)))
        return heading * speed

    return program


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    q = make_query(p["query"], p["query_size"])
    program = program_of(q, p["alpha"], p["epsilon"], p["max_speed"])
    return build_run(p, program, lattice(p), metrics=flock_metrics())


params = platform(*LATTICE, radius=40.0)
params.update(query_params())
params["alpha"] = Param(
    0.3, "turning rate toward the neighbours' mean (0..1)", float, min=0.0, max=1.0
)
params["epsilon"] = Param(0.1, "noise: length of the random vector added per round", float, min=0.0)

SCENARIO = register(
    Scenario(
        name="vicsek",
        summary="a Vicsek flock: random headings align into one (vicsek)",
        params=params,
        build=build,
        metrics=describe(*FLOCK),
        duration=100.0,
        tags=("flocking",),
        pair_metrics=True,  # nearest, min_distance
    )
)
