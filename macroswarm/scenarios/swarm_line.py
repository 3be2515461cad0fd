"""``line``: the followers line up through the leader (MacroSwarm ``line``, paper Sect. 6).

The paper's block-verification setup (see :mod:`._formation`): followers in id order fill the
left half and the right half of a line along x, ``spacing`` metres apart.

Metrics: ``in_slot``, ``slot_error``, ``lost`` (see :mod:`._formation`) and
``line_deviation``, the paper's mean ``|y − y_leader|`` (metres; 0 once formed). Recorded:
``offset`` (slot offset, m), ``lost`` and ``leader`` (true at the leader device).
"""

from __future__ import annotations

from typing import Any

from ._formation import (
    build_formation,
    common_params,
    formation_scenario,
    relative,
)
from .registry import Param, register


def line_deviation(frame: Any, xp: Any) -> Any:
    """Metric: ``|y − y_leader|`` of every device, metres."""
    return xp.abs(relative(frame)[..., 1])


def build(p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Simulation and run options from the resolved parameters."""
    from ..swarm.pattern import Line

    return build_formation(p, Line(p["spacing"]), ("line_deviation", line_deviation))


params = common_params()
params["spacing"] = Param(20.0, "distance between neighbours on the line, m", float, min=0.0)

SCENARIO = register(
    formation_scenario(
        "line",
        "followers line up through the leader (pattern formation, line)",
        params,
        build,
        ("line_deviation", "mean |y - y_leader| of the followers, m (0 once formed)"),
    )
)
