"""``towards-leader``: followers gather at a leader keeping a distance from each other.

The paper's separation experiment (Sect. 6): ``normalize(w · sink_at(leader) +
separation(v, OneHopNeighbourhoodWithinRange(distance)))`` with ``w = 0.05``, on the 7 × 7
jittered lattice (40 m step, twice the separation ``distance``, so the followers visibly gather)
with the leader in the centre. ``weighting="inverse_distance"`` (the default
here) pushes hardest from the nearest neighbour so the spacing settles at ``distance``;
``"reference"`` is the reference's plain mean, with which devices in a crowd can end up on top
of each other.

Metrics: ``delta`` (the paper's δ(t), Sect. 6.1: the mean over the alive drones of each one's
mean distance to its 4 nearest others, m; :func:`macroswarm.metrics.paper.make_nearest_distance`),
``nearest`` (mean distance to the nearest neighbour, m: settles near ``distance``), ``rho`` (a
diagnostic: mean distance to the 3 nearest, m, what the artifact computed as its "nearest 4"
with the drone itself among them), ``min_distance`` (m: stays
well above 0 with ``inverse_distance``), ``leader_distance`` (mean follower–leader distance, m:
halves, then holds; docs/scenarios-notes.md).

Failures (the paper's K at T_k, as in the formation scenarios): ``failure_fraction`` of the
devices are removed at ``failure_at`` s, the leader never; the metrics then count the alive
devices only.
"""

from __future__ import annotations

from typing import Any

from ..core import ZERO, mid, normalize, rep
from ..metrics import leader_distance, min_distance, nearest, nearest_k, paper
from ..swarm.flocking import OneHopNeighbourhoodWithinRange, separation
from ..swarm.leader import sink_at
from ._swarm_common import describe
from ._template import LATTICE, build_run, centre_id, lattice, platform
from .registry import Param, Scenario, register


def program_of(leader: int, distance: float, weight: float, weighting: str):
    """The aggregate program (the paper's listing, in Python)."""
    query = OneHopNeighbourhoodWithinRange(distance)

    def program() -> Any:
        lead = mid() == leader

        def step(v: Any) -> Any:
            return normalize(sink_at(lead) * weight + separation(v, query, weighting=weighting))

        return rep(ZERO, step)

    return program


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    leader = centre_id(p)
    metrics = {
        "nearest": nearest,
        "rho": nearest_k(3),
        "min_distance": min_distance,
        "leader_distance": leader_distance(leader),
        "delta": paper.make_nearest_distance(4),
    }
    program = program_of(leader, p["distance"], p["sink_weight"], p["weighting"])
    return build_run(p, program, lattice(p), metrics=metrics, leader=leader, spare=[leader])


params = platform(*LATTICE, rows=7, cols=7, step=40.0, jitter=2.0, radius=60.0, record_every=5.0)
params["distance"] = Param(20.0, "separation distance, m", float, min=0.0)
params["sink_weight"] = Param(0.05, "weight of sink_at against separation", float, min=0.0)
params["weighting"] = Param(
    "inverse_distance",
    "separation weighting: 'inverse_distance' or 'reference'",
    str,
    choices=("inverse_distance", "reference"),
)
params.update(platform("failure_fraction", "failure_at"))

SCENARIO = register(
    Scenario(
        name="towards-leader",
        summary="followers gather at the leader keeping a distance (sink_at + separation)",
        params=params,
        build=build,
        metrics=describe(
            "nearest",
            "min_distance",
            rho="diagnostic: mean distance to the 3 nearest devices, m (the artifact's "
            "'nearest 4' with the drone itself counted)",
            delta="the paper's delta(t): mean distance of each drone to its 4 nearest "
            "others, averaged over the drones, m",
            leader_distance="mean distance of the followers from the leader, m",
        ),
        duration=300.0,
        tags=("leader", "flocking"),
        pair_metrics=True,  # nearest, rho, delta, min_distance
    )
)
