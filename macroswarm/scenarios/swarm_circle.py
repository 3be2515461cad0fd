"""``circle``: the followers form a circle around the leader (MacroSwarm ``centeredCircle``).

The paper's block-verification setup (see :mod:`._formation`): follower ``i`` of ``n`` sits at
angle ``2π·i/n`` on a circle of ``circle_radius`` metres centred on the leader.

Metrics (see :mod:`._formation`): the paper's ``errors``, ``error_fraction`` and ``rho_bar``
(its ρ̄(t), the mean distance of the alive followers from the leader, metres; the radius once
formed); the diagnostics ``in_slot``, ``slot_error``, ``lost`` and ``distance`` (the same mean,
kept under its old name). Recorded:
``offset`` (slot offset, m), ``lost`` and ``leader`` (true at the leader device).
"""

from __future__ import annotations

from typing import Any

from ..metrics import length, paper
from ._formation import (
    build_formation,
    common_params,
    formation_scenario,
    relative,
)
from ._template import centre_id
from .registry import Param, register


def distance(frame: Any, xp: Any) -> Any:
    """Metric: distance of every device from the leader, metres."""
    return length(relative(frame), xp)


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    from ..swarm.pattern import Circle

    rho_bar = ("rho_bar", paper.make_leader_distance(centre_id(p)))
    return build_formation(
        p, Circle(p["circle_radius"]), ("distance", distance), paper_metric=rho_bar
    )


params = common_params()
params["circle_radius"] = Param(60.0, "radius of the circle, m", float, min=0.0)

SCENARIO = register(
    formation_scenario(
        "circle",
        "followers form a circle around the leader (pattern formation, centeredCircle)",
        params,
        build,
        ("distance", "mean follower distance from the leader, m (circle_radius once formed)"),
        (
            "rho_bar",
            "the paper's rho_bar(t): mean follower distance from the leader, m "
            "(circle_radius once formed)",
        ),
    )
)
