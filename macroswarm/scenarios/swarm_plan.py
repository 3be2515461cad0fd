"""``two-goal-plan``: a mission of two goals, led by one device (Sect. 4.8).

The paper's listing::

    execute.once(
      plan(goTo(goalOne)).endWhen(G(leader, isClose(goalOne), x => x)),
      plan(goTo(goalTwo)).endWhen(G(leader, isClose(goalTwo), x => x)),
    ).run()

in Python with ``broadcast`` for ``G(leader, ·, identity)``; the leader (the centre device)
decides when a goal is reached and its plan index spreads to everyone. The devices also keep
``spacing`` metres apart (``separation``): collapsed on one point they would pass stale values
around on zero-length hops and miss the leader's switch. ``mode=repeat`` loops the mission.

Metrics: ``plan`` (mean plan index: 0, then 1, then 2 once a ``once`` mission is over),
``goal_one_distance`` and ``goal_two_distance`` (mean distance of the devices from each goal,
m: the first drops, then the second).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..core import mid, normalize
from ..core.vector import ZERO
from ..lib import broadcast
from ..metrics import distance_to, mean_output
from ..swarm.flocking import OneHopNeighbourhoodWithinRange, separation
from ..swarm.movement import go_to, is_close
from ..swarm.planning import execute, plan
from ._template import LATTICE, build_run, centre_id, lattice, platform
from .registry import Param, Scenario, register


def program_of(leader: int, goal_one: Any, goal_two: Any, spacing: float, repeat: bool):
    """The aggregate program; also outputs ``plan``, the index of the plan being executed."""
    near = OneHopNeighbourhoodWithinRange(spacing)
    ex = execute.repeat if repeat else execute.once

    def program() -> dict[str, Any]:
        lead = mid() == leader
        keep = separation(ZERO, near, weighting="inverse_distance")
        mission = ex(
            plan(normalize(go_to(goal_one) + keep)).end_when(broadcast(lead, is_close(goal_one))),
            plan(normalize(go_to(goal_two) + keep)).end_when(broadcast(lead, is_close(goal_two))),
        )
        index, velocity = mission.run_with_index(lead)
        return {"velocity": velocity, "plan": index}

    return program


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    g1 = np.array([p["goal_one_x"], p["goal_one_y"], 0.0])
    g2 = np.array([p["goal_two_x"], p["goal_two_y"], 0.0])
    leader = centre_id(p)
    prog = program_of(leader, g1, g2, p["spacing"], p["mode"] == "repeat")
    metrics = {
        "plan": mean_output("plan"),
        "goal_one_distance": distance_to(g1),
        "goal_two_distance": distance_to(g2),
    }
    return build_run(p, prog, lattice(p), metrics=metrics, record=("plan",), leader=leader)


params = platform(*LATTICE, rows=4, cols=4, step=10.0, radius=30.0, record_every=5.0)
params["goal_one_x"] = Param(100.0, "goal one, x (m)", float)
params["goal_one_y"] = Param(0.0, "goal one, y (m)", float)
params["goal_two_x"] = Param(100.0, "goal two, x (m)", float)
params["goal_two_y"] = Param(100.0, "goal two, y (m)", float)
params["spacing"] = Param(8.0, "devices keep this far apart, m", float, min=0.0)
params["mode"] = Param(
    "once", "'once' (stop after goal two) or 'repeat'", str, choices=("once", "repeat")
)

SCENARIO = register(
    Scenario(
        name="two-goal-plan",
        summary="the swarm, led by one device, reaches goal one and then goal two (planning)",
        params=params,
        build=build,
        metrics={
            "plan": "mean plan index of the devices: 0 (goal one), 1 (goal two), 2 (mission over)",
            "goal_one_distance": "mean distance of the devices from goal one, m",
            "goal_two_distance": "mean distance of the devices from goal two, m",
        },
        columns={"plan": "the device's plan index: 0 (goal one), 1 (goal two), 2 (mission over)"},
        duration=300.0,
        tags=("planning",),
    )
)
