"""``spin-around``: followers orbit a leader (MacroSwarm ``spinAround``).

``normalize(spin_around(leader) + w · sink_at(leader))``: the tangent around the leader plus a
little pull toward it, which keeps the orbit from drifting outward.

Metrics: ``angular_velocity`` (mean angular velocity around the leader, rad/s: positive, i.e.
counter-clockwise, about speed / radius), ``tangential_speed`` (mean speed around the leader,
m/s: close to the top speed), ``leader_distance`` (mean orbit radius, m).
"""

from __future__ import annotations

from typing import Any

from ..core import mid, normalize
from ..metrics import angular_velocity, leader_distance, tangential_speed
from ..swarm.leader import sink_at, spin_around
from ._template import LATTICE, build_run, centre_id, lattice, platform
from .registry import Param, Scenario, register


def program_of(leader: int, pull: float):
    """The aggregate program."""

    def program() -> Any:
        lead = mid() == leader
        return normalize(spin_around(lead) + sink_at(lead) * pull)

    return program


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    leader = centre_id(p)
    metrics = {
        "angular_velocity": angular_velocity(leader),
        "tangential_speed": tangential_speed(leader),
        "leader_distance": leader_distance(leader),
    }
    return build_run(p, program_of(leader, p["pull"]), lattice(p), metrics=metrics, leader=leader)


params = platform(*LATTICE, rows=5, cols=5, step=15.0, radius=40.0)
params["pull"] = Param(0.1, "weight of sink_at, keeps the radius", float, min=0.0)

SCENARIO = register(
    Scenario(
        name="spin-around",
        summary="followers orbit the leader counter-clockwise (spin_around)",
        params=params,
        build=build,
        metrics={
            "angular_velocity": "mean angular velocity around the leader, rad/s (ccw > 0)",
            "tangential_speed": "mean speed of the followers around the leader, m/s",
            "leader_distance": "mean distance of the followers from the leader (orbit radius), m",
        },
        duration=120.0,
        tags=("leader",),
    )
)
