"""``cucker-smale``: a Cucker–Smale flock (MacroSwarm ``cuckerSmale``, Sect. 4.4).

``rep(brownian(), v -> normalize(cucker_smale(v, query, strength, epsilon)) · speed)``: each
device adds to its velocity the differences with its neighbours' velocities weighted by
``strength / distance`` (near neighbours count more), plus noise.

Metrics: ``order`` (above 0.9 once the flock has formed), ``spread``, ``nearest``,
``min_distance`` (m).
"""

from __future__ import annotations

from typing import Any

from ..core import normalize, rep
from ..metrics import flock_metrics
from ..swarm.flocking import cucker_smale
from ..swarm.movement import brownian
from ._swarm_common import FLOCK, describe, make_query, query_params
from ._template import LATTICE, build_run, lattice, platform
from .registry import Param, Scenario, register


def program_of(query: Any, strength: float, epsilon: float, speed: float):
    """The aggregate program."""

    def program() -> Any:
        def step(v: Any) -> Any:
            return normalize(cucker_smale(v, query, strength, epsilon))

        return rep(brownian(), step) * speed

    return program


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    q = make_query(p["query"], p["query_size"])
    program = program_of(q, p["strength"], p["epsilon"], p["max_speed"])
    return build_run(p, program, lattice(p), metrics=flock_metrics())


params = platform(*LATTICE, radius=40.0)
params.update(query_params())
params["strength"] = Param(0.5, "coupling: a neighbour at d m weighs strength/d", float, min=0.0)
params["epsilon"] = Param(0.1, "noise: length of the random vector added per round", float, min=0.0)

SCENARIO = register(
    Scenario(
        name="cucker-smale",
        summary="a Cucker-Smale flock: velocities align, near neighbours weigh more",
        params=params,
        build=build,
        metrics=describe(*FLOCK),
        duration=100.0,
        tags=("flocking",),
        pair_metrics=True,  # nearest, min_distance
    )
)
