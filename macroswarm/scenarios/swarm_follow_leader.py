"""``follow-leader``: the leader wanders, everyone takes its velocity (``alignWithLeader``).

The leader flies a random walk (``maintain_trajectory(brownian, period)``); ``align_with_leader``
spreads its velocity with gradient-cast, so the whole swarm moves as one body.

Metrics: ``velocity_error`` (mean ``|v_i − v_leader|``, m/s: 0 except for the few rounds after
each change of the leader's heading), ``order`` (1 when all fly the same way), ``spread`` (m:
constant, the swarm keeps its shape).
"""

from __future__ import annotations

from typing import Any

from ..core import mid
from ..metrics import order, spread, velocity_error
from ..swarm.leader import align_with_leader
from ..swarm.movement import brownian, maintain_trajectory
from ._swarm_common import describe
from ._template import LATTICE, build_run, centre_id, lattice, platform
from .registry import Param, Scenario, register


def program_of(leader: int, period: float):
    """The aggregate program."""

    def program() -> Any:
        lead = mid() == leader
        return align_with_leader(lead, maintain_trajectory(brownian, period))

    return program


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    leader = centre_id(p)
    metrics = {"velocity_error": velocity_error(leader), "order": order, "spread": spread}
    program = program_of(leader, p["period"])
    return build_run(p, program, lattice(p), metrics=metrics, leader=leader)


params = platform(*LATTICE, rows=5, cols=5, step=15.0, radius=40.0)
params["period"] = Param(20.0, "the leader keeps each random heading this long, s", float, min=0.01)

SCENARIO = register(
    Scenario(
        name="follow-leader",
        summary="the leader wanders and the swarm takes its velocity (align_with_leader)",
        params=params,
        build=build,
        metrics=describe(
            "order", "spread", velocity_error="mean |v_i - v_leader| of the followers, m/s"
        ),
        duration=200.0,
        tags=("leader",),
    )
)
